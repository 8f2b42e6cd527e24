"""From a path on the command line to a library: a .hitab spec is checked and compiled in
memory, anything else is loaded as a library JSON file."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from hitabc.compiler import compile_program
from hitabc.core.catalog import Catalog
from hitabc.core.errors import HitabError, SpecError
from hitabc.library import check_library, load_library
from hitabc.model.check import CheckResult, check


def is_spec(path: str) -> bool:
    return path.endswith(".hitab")


def compile_specs(
    files: Sequence[str], catalog: Catalog | None = None, entries: Sequence[str] | None = None
) -> tuple[dict[str, Any], CheckResult]:
    """Check and compile. An error of either phase carries the sources (`e.sources`), so
    its diagnostics print with the spec line and a caret."""
    result = check(files, catalog)
    try:
        if not result.ok:
            raise SpecError(result.errors)
        library = compile_program(result.program, list(entries) if entries else None)
        # What the runtime may rely on holds for compiled specs too (a hierarchy too deep to
        # run is legal in the language, say).
        check_library(library, files[0], catalog)
        return library, result
    except HitabError as e:
        e.sources = result.sources  # type: ignore[attr-defined]
        raise


def library_from(
    path: str, catalog: Catalog | None = None, entries: list[str] | None = None
) -> dict[str, Any]:
    """The library a path names: compile a spec, or load a compiled/trained library. Given
    a catalog, a library may use only the primitives it holds (see check_library)."""
    if not is_spec(path):
        return load_library(path, catalog)
    return compile_specs([path], catalog, entries)[0]
