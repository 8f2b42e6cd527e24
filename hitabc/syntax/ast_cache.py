"""Parsed files kept between runs of the command line, in the cache folder's `parsed/`.

`hitabc validate` of the shipped formations spends more of its time importing Lark, loading
its tables and parsing eight unchanged files than checking them. A file parsed before (the
same text at the same path: the spans carry the path) is read back instead, with pickle, as
Lark keeps its own tables. An entry is named by a digest of the path, the text and
everything the tree depends on: the grammar, the modules that build the tree (this package
and hitabc.core's spans and records), Lark's version and Python's. Changing any of them
makes new names, so an entry is never read by a hitabc that would have parsed the file
differently. Only files that parsed are kept; an unreadable entry is parsed again.
The folder holds at most MAX_FILES entries (the oldest go first).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import sys
from pathlib import Path

from hitabc.core import cache, errors, records
from hitabc.syntax import ast

MAX_FILES = 500
#: The modules of this package whose code decides what a parse gives.
_SOURCES = ("ast.py", "builder.py", "scenario_builder.py", "parser.py", "ast_cache.py")


@functools.cache
def _layout() -> bytes | None:
    """A digest of what the tree of a text depends on besides the text; None (no cache)
    when a source cannot be read."""
    from hitabc.syntax.parser import grammar_text

    h = hashlib.sha256(sys.version.encode("utf-8"))
    try:
        here = Path(__file__).parent
        for name in _SOURCES:
            h.update((here / name).read_bytes())
        for module in (errors, records):
            h.update(Path(module.__file__ or "").read_bytes())
        h.update(_lark_init().read_bytes())
    except OSError:
        return None
    h.update(grammar_text().encode("utf-8"))
    return h.digest()


def _lark_init() -> Path:
    """Lark's `__init__.py` (it holds its version), found without importing Lark."""
    for folder in sys.path:
        candidate = Path(folder or ".") / "lark" / "__init__.py"
        if candidate.is_file():
            return candidate
    raise OSError("lark not found")


def _entry(text: str, path: str) -> Path | None:
    layout, folder = _layout(), cache.cache_folder()
    if layout is None or folder is None:
        return None
    h = hashlib.sha256(layout)
    h.update(path.encode("utf-8", "surrogateescape") + b"\0")
    h.update(text.encode("utf-8", "surrogateescape"))
    return folder / "parsed" / f"{h.hexdigest()[:40]}.pickle"


def load(text: str, path: str) -> ast.SourceFile | None:
    """The tree kept for this text at this path, if any."""
    entry = _entry(text, path)
    if entry is None:
        return None
    try:
        tree = pickle.loads(entry.read_bytes())
    except Exception:  # noqa: BLE001 - missing, damaged or from elsewhere: parse again
        return None
    return tree if isinstance(tree, ast.SourceFile) and tree.path == path else None


def store(text: str, path: str, tree: ast.SourceFile) -> None:
    """Keep a tree (a failure to write is no error: the cache may always be missing)."""
    entry = _entry(text, path)
    if entry is None:
        return
    try:
        data = pickle.dumps(tree, protocol=pickle.HIGHEST_PROTOCOL)
    except (RecursionError, pickle.PicklingError):  # a tree nested too deep to pickle
        return
    with contextlib.suppress(OSError):
        entry.parent.mkdir(mode=0o700, exist_ok=True)
        cache.write_atomically(entry, data)
        _prune(entry.parent)


def _prune(folder: Path) -> None:
    """Down to four fifths of MAX_FILES, the oldest first, once it holds more."""
    with contextlib.suppress(OSError):
        names = os.listdir(folder)
        if len(names) <= MAX_FILES:
            return
        aged = sorted(names, key=lambda n: os.stat(folder / n).st_mtime)
        for name in aged[: len(names) - MAX_FILES * 4 // 5]:
            with contextlib.suppress(OSError):
                os.unlink(folder / name)
