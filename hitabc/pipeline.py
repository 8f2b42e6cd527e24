"""From a path on the command line to a library: a .hitab spec is checked and compiled in
memory, anything else is loaded as a library JSON file."""

from __future__ import annotations

from typing import Any

from .catalog import Catalog
from .check import load_valid
from .compile import compile_program
from .errors import HitabError
from .library import check_library, load_library


def is_spec(path: str) -> bool:
    return path.endswith(".hitab")


def library_from(path: str, catalog: Catalog | None = None,
                 entries: list[str] | None = None) -> dict[str, Any]:
    """The library a path names: compile a spec, or load a compiled/trained library. Given
    a catalog, a library may use only the primitives it holds (see check_library)."""
    if not is_spec(path):
        return load_library(path, catalog)
    result = load_valid([path], catalog)
    try:
        library = compile_program(result.program, entries)
        # What the runtime may rely on holds for compiled specs too (a hierarchy too deep to
        # run is legal in the language, say).
        check_library(library, path, catalog)
        return library
    except HitabError as e:
        e.sources = result.sources  # type: ignore[attr-defined]
        raise
