"""The `hitabc` command line (docs/cli.md). The commands register themselves on the group in
`app`; importing this package loads them all."""

from hitabc.cli import editor_commands, run_commands, spec_commands  # noqa: F401 - register
from hitabc.cli.app import cli, main

__all__ = ["cli", "main"]
