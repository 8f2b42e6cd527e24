"""The front door of the front end: load a spec with its includes, then validate it."""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterable, Iterator, Mapping, MutableMapping
from dataclasses import dataclass, field

from hitabc.core.catalog import Catalog
from hitabc.core.errors import Diagnostic, SpecError
from hitabc.model.loader import load_program
from hitabc.model.program import Program
from hitabc.model.validate import validate
from hitabc.syntax import ast

_UNREADABLE = frozenset({"E001", "E002", "E003", "E004", "E005", "E006", "E010", "E011", "E033"})


@dataclass
class CheckResult:
    program: Program
    diagnostics: list[Diagnostic]
    sources: dict[str, str] = field(default_factory=dict)

    @property
    def errors(self) -> list[Diagnostic]:
        return [d for d in self.diagnostics if d.is_error]

    @property
    def ok(self) -> bool:
        return not self.errors


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """Parsing allocates many objects and no garbage cycles: the cyclic collector only costs
    time here (an eighth of a 10,000-line compile, benchmarks/RESULTS.md)."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def check(
    paths: Iterable[str],
    catalog: Catalog | None = None,
    overlay: Mapping[str, str] | None = None,
    parsed: MutableMapping[tuple[str, str], ast.SourceFile] | None = None,
) -> CheckResult:
    """Load and validate; every diagnostic of every phase, sorted by position. `overlay` maps
    resolved paths to texts that replace those files (an editor's unsaved buffers); `parsed`
    keeps parsed files from one call to the next (the language server's)."""
    with _gc_paused():
        program, diags, sources = load_program(paths, catalog, overlay, parsed)
        # A file that did not load leaves holes; validating the rest would mostly echo them.
        if not any(d.code in _UNREADABLE for d in diags):
            diags = diags + validate(program)
    diags = sorted(set(diags), key=Diagnostic.sort_key)
    return CheckResult(program, diags, sources)


def load_valid(paths: Iterable[str], catalog: Catalog | None = None) -> CheckResult:
    """As check(), but raise SpecError when there is any error."""
    result = check(paths, catalog)
    if not result.ok:
        raise SpecError(result.errors)
    return result
