"""The user's cache folder for what hitabc derives from its own sources and keeps between
runs (the parser's tables, the record classes' compiled methods): `~/.cache/hitabc`, or
`$XDG_CACHE_HOME/hitabc`. Nothing in it is needed: every entry is rebuilt when missing, and
HITABC_NO_CACHE=1 turns the folder off."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

#: Whether parsed .hitab files are kept in the cache folder (hitabc/syntax/ast_cache.py). The
#: command line turns it on: its runs are short and mostly read unchanged files. Elsewhere
#: (the language server, the API, the tests) a file is parsed each time it is read.
KEEP_PARSED_FILES = False


def cache_folder() -> Path | None:
    """The folder, made if needed (private to the user); None when HITABC_NO_CACHE is set,
    the folder cannot be made or written, or it is not safe to read: what it holds is loaded
    as Python objects (pickled parser tables and trees, marshalled methods), so it must be the
    user's own and writable by no one else."""
    if os.environ.get("HITABC_NO_CACHE"):
        return None
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(base) / "hitabc"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:
        return None
    if not os.access(folder, os.W_OK) or not _private(folder):
        return None
    return folder


def _private(folder: Path) -> bool:
    """Owned by this user and not writable by its group or others (POSIX)."""
    getuid = getattr(os, "getuid", None)
    if getuid is None:  # Windows: the user's profile folder is private already
        return True
    try:
        st = folder.stat()
    except OSError:
        return False
    return st.st_uid == getuid() and not st.st_mode & 0o022


def write_atomically(path: Path, data: bytes) -> None:
    """Replace `path` with `data` so that a reader sees the old file or the new one, never
    half of one; a failure leaves the old file (a cache may always be missing)."""
    import tempfile

    with contextlib.suppress(OSError):
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".")
        try:
            with os.fdopen(fd, "wb") as out:
                out.write(data)
            os.replace(tmp, path)
        except OSError:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
