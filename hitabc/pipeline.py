"""From a path on the command line to a library: a .hitab spec is checked and compiled in
memory, anything else is loaded as a library JSON file."""

from __future__ import annotations

from typing import Any

from .catalog import Catalog
from .check import load_valid
from .compile import compile_program
from .errors import HitabError
from .library import load_library


def is_spec(path: str) -> bool:
    return path.endswith(".hitab")


def library_from(path: str, catalog: Catalog | None = None,
                 entries: list[str] | None = None) -> dict[str, Any]:
    """The library a path names: compile a spec, or load a compiled/trained library."""
    if not is_spec(path):
        return load_library(path)
    result = load_valid([path], catalog)
    try:
        return compile_program(result.program, entries)
    except HitabError as e:
        e.sources = result.sources  # type: ignore[attr-defined]
        raise
