"""`hitabc examples [DIR]`: copy the shipped specs, demonstrations and scenarios out of the
installed package, so that the tutorial works after `pip install hitabc`."""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import click

from hitabc.cli.app import cli, command
from hitabc.core.errors import Diagnostic, Span, UsageError

#: What is not an example: the package's own files.
_SKIPPED = {"__init__.py", "__pycache__"}


def example_files() -> list[tuple[str, Any]]:
    """(relative path, file) of every shipped example, sorted by path."""
    found: list[tuple[str, Any]] = []
    stack: list[tuple[str, Any]] = [("", resources.files("hitabc.examples"))]
    while stack:
        prefix, folder = stack.pop()
        for item in folder.iterdir():
            if item.name in _SKIPPED or item.name.endswith(".pyc"):
                continue
            rel = f"{prefix}{item.name}"
            if item.is_dir():
                stack.append((rel + "/", item))
            else:
                found.append((rel, item))
    return sorted(found, key=lambda f: f[0])


def copy_examples(target: Path, force: bool = False) -> int:
    """Copy every example under `target`; the number of files. Existing files are kept
    (UsageError naming the first) unless `force`."""
    files = example_files()
    if not force:
        clash = next((rel for rel, _ in files if (target / rel).exists()), None)
        if clash is not None:
            raise UsageError(
                Diagnostic(
                    "E071",
                    f"'{target / clash}' exists; nothing was copied",
                    Span(str(target), 0, 0),
                    hint="give another folder, or --force to replace the examples in it",
                )
            )
    for rel, item in files:
        dest = target / rel
        dest.parent.mkdir(parents=True, exist_ok=True)
        dest.write_bytes(item.read_bytes())
    return len(files)


@cli.command()
@click.argument("folder", default="hitabc-examples", required=False, type=click.Path())
@click.option("--force", is_flag=True, help="Replace example files already in FOLDER.")
@command
def examples(folder: str, force: bool) -> None:
    """Copy the example specs, demonstrations and scenarios into FOLDER
    (default: hitabc-examples)."""
    target = Path(folder)
    if target.exists() and not target.is_dir():
        raise UsageError(Diagnostic("E071", "is not a folder", Span(folder, 0, 0)))
    n = copy_examples(target, force)
    click.echo(f"{n} example files in {target}/ (start with {target}/formations/column.hitab)")
