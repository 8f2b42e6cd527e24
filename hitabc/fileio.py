"""Writing output files so that a failure midway, an interrupt or a full disk never leaves a
half-written file over a good one: write a temporary file beside it, then rename."""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO

from .errors import Diagnostic, HitabError, Span


class OutputError(HitabError):
    """An output file could not be written."""


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO]:
    """Open a temporary file next to `path`; on success it replaces `path` atomically."""
    target = Path(path)
    if target.is_dir():
        raise OutputError(Diagnostic("E006", f"'{target}' is a directory",
                                     Span(str(target), 0, 0)))
    directory = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=directory)
    except OSError as e:
        raise OutputError(Diagnostic("E006", f"cannot write '{target}': {e.strerror}",
                                     Span(str(target), 0, 0))) from e
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"encoding": "utf-8",
                                                            "newline": ""})) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException as e:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(e, OSError):
            raise OutputError(Diagnostic("E006", f"cannot write '{target}': {e.strerror}",
                                         Span(str(target), 0, 0))) from e
        raise


def write_text(path: str | os.PathLike[str], text: str) -> None:
    with atomic_open(path, "w") as fh:
        fh.write(text)


def write_with(path: str | os.PathLike[str], writer: Callable[[str], None]) -> None:
    """For libraries that write by file name (matplotlib): write to a temp name, rename."""
    target = Path(path)
    suffix = target.suffix
    fd, tmp = tempfile.mkstemp(prefix=f".{target.stem}.", suffix=suffix,
                               dir=target.parent if str(target.parent) else ".")
    os.close(fd)
    try:
        writer(tmp)
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
