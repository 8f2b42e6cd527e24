"""The `hitabc` command line (docs/cli.md). The commands register themselves on the group in
`app`; importing this package loads them all."""

from hitabc.cli import (  # noqa: F401 - register the commands
    demonstrate_command,
    editor_commands,
    examples_command,
    run_commands,
    scenario_commands,
    score_command,
    spec_commands,
    studio_commands,
)
from hitabc.cli.app import cli, main

__all__ = ["cli", "main"]
