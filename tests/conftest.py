"""Shared test fixtures: the repository root, the shipped specs, the corpora, and a helper that
runs the click CLI in-process."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from click.testing import CliRunner, Result

from hitabc.library import LibraryData

ROOT = Path(__file__).resolve().parent.parent
SPECS: list[Path] = sorted((ROOT / "specs").rglob("*.hitab"))
CORPUS = ROOT / "tests" / "corpus"
BAD: list[Path] = sorted((CORPUS / "bad").glob("*.hitab"))
GOOD: list[Path] = sorted((CORPUS / "good").glob("*.hitab"))


def run_cli(*args: str) -> Result:
    """Invoke `hitabc ARGS...` in-process; stdout and stderr stay apart on the result.

    Exceptions are not caught by the runner, so an uncaught one fails the test with its
    traceback. Exit codes that depend on `hitabc.cli.main` (usage errors: 2) need a subprocess.
    """
    from hitabc.cli import cli

    return CliRunner(catch_exceptions=False).invoke(cli, list(args))


def rel_id(path: Path) -> str:
    """A short test id for a corpus or spec file."""
    return path.relative_to(ROOT).as_posix()


def typed(doc: dict[str, Any] | LibraryData) -> LibraryData:
    """A library document (as a test builds or changes it) as the typed library every phase
    reads; the document is not checked first."""
    return doc if isinstance(doc, LibraryData) else LibraryData.from_json(doc)
