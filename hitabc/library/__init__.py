"""The library phase: compiled and trained library files (docs/library-format.md), read,
checked and written. Nothing outside this package parses or validates library JSON."""

from hitabc.library.files import (
    MAX_DEPTH,
    MAX_LIBRARY_BYTES,
    check_library,
    dumps,
    load_library,
    parse_library,
    save_library,
)
from hitabc.library.references import MAX_HIERARCHY_DEPTH, MAX_HIERARCHY_PATHS

__all__ = [
    "MAX_DEPTH",
    "MAX_HIERARCHY_DEPTH",
    "MAX_HIERARCHY_PATHS",
    "MAX_LIBRARY_BYTES",
    "check_library",
    "dumps",
    "load_library",
    "parse_library",
    "save_library",
]
