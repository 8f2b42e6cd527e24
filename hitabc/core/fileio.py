"""Writing output files so that a failure midway, an interrupt or a full disk never leaves a
half-written file over a good one: write a temporary file beside it, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from hitabc.core.errors import Diagnostic, HitabError, Span


class OutputError(HitabError):
    """An output file could not be written."""


def _cannot_write(target: Path, e: OSError) -> OutputError:
    return OutputError(
        Diagnostic("E006", f"cannot write '{target}': {e.strerror or e}", Span(str(target), 0, 0))
    )


def _temporary(target: Path, suffix: str) -> tuple[int, str]:
    """A new temporary file in the target's folder: (descriptor, name)."""
    if target.is_dir():
        raise OutputError(Diagnostic("E006", f"'{target}' is a directory", Span(str(target), 0, 0)))
    directory = target.parent if str(target.parent) else Path(".")
    try:
        return tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=directory)
    except OSError as e:
        raise _cannot_write(target, e) from e


def check_writable(path: str | os.PathLike[str]) -> None:
    """Raise OutputError now if `path` could not be written later (a directory, or a folder
    that does not exist or refuses us): a long run should not end in that discovery."""
    fd, tmp = _temporary(Path(path), ".tmp")
    os.close(fd)
    os.unlink(tmp)


@contextlib.contextmanager
def _replacing(target: Path, tmp: str) -> Iterator[None]:
    """Run the body that fills `tmp`, then rename it over `target`; on any failure (an
    interrupt included) remove `tmp` and leave `target` as it was."""
    try:
        yield
        os.replace(tmp, target)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise _cannot_write(target, e) from e
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file next to `path`; on success it replaces `path` atomically."""
    target = Path(path)
    fd, tmp = _temporary(target, ".tmp")
    text = "b" not in mode
    with (
        _replacing(target, tmp),
        os.fdopen(fd, mode, encoding="utf-8" if text else None, newline="" if text else None) as fh,
    ):
        yield fh
        fh.flush()
        os.fsync(fh.fileno())


def write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_with(path: str | os.PathLike[str], writer: Callable[[str], None]) -> None:
    """For libraries that write by file name (matplotlib): write to a temp name, rename.
    The temporary name keeps the suffix, which such libraries read as the format."""
    target = Path(path)
    fd, tmp = _temporary(target, target.suffix)
    os.close(fd)
    with _replacing(target, tmp):
        writer(tmp)
