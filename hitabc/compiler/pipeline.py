"""From a path on the command line to a library: a .hitab spec is checked and compiled in
memory, anything else is loaded as a library JSON file."""

from __future__ import annotations

from collections.abc import Sequence

from hitabc.compiler import compile_program
from hitabc.core.catalog import Catalog
from hitabc.core.errors import HitabError, SpecError
from hitabc.library import LibraryData, library_data, read_library
from hitabc.model.check import CheckResult, check


def is_spec(path: str) -> bool:
    return path.endswith(".hitab")


def compile_specs(
    files: Sequence[str], catalog: Catalog | None = None, entries: Sequence[str] | None = None
) -> tuple[LibraryData, CheckResult]:
    """Check and compile. An error of either phase carries the sources (`e.sources`), so
    its diagnostics print with the spec line and a caret."""
    result = check(files, catalog)
    try:
        if not result.ok:
            raise SpecError(result.errors)
        doc = compile_program(result.program, list(entries) if entries else None)
        # What the runtime may rely on holds for compiled specs too (a hierarchy too deep to
        # run is legal in the language, say); their shape is the compiler's, not a file's.
        return library_data(doc, files[0], catalog, schema=False), result
    except HitabError as e:
        e.sources = result.sources  # type: ignore[attr-defined]
        raise


def library_from(
    path: str, catalog: Catalog | None = None, entries: list[str] | None = None
) -> LibraryData:
    """The library a path names: compile a spec, or load a compiled/trained library. Given
    a catalog, a library may use only the primitives it holds (see check_library)."""
    if not is_spec(path):
        return read_library(path, catalog)
    return compile_specs([path], catalog, entries)[0]
