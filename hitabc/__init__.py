"""hitabc: a language and toolchain for HiTAB, hierarchical training of agent behaviors.

The Python API (docs/api.md) is at the package root::

    import hitabc
    lib = hitabc.compile(["specs/formations/formations.hitab"])
    trained = lib.train("specs/formations/demos")
    run = trained.run("Column", agents={"Mid": 10}, seed=0, steps=3000)

Names are imported when first used, so that `import hitabc` (and the command line) stays
cheap."""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING, Any

from hitabc.core.version import __version__

#: Public names, by the module that defines them.
_API = {
    "check",
    "compile",
    "load",
    "load_file",
    "read_demonstrations",
    "validate",
    "primitive_catalog",
    "Library",
    "Run",
    "DemonstrationFiles",
}
_ERRORS = {
    "Diagnostic",
    "Span",
    "HitabError",
    "SpecError",
    "LibraryError",
    "DemoError",
    "RunError",
    "UsageError",
}

__all__ = [
    "CheckResult",
    "DemoError",
    "DemonstrationFiles",
    "Diagnostic",
    "HitabError",
    "Library",
    "LibraryError",
    "Run",
    "RunError",
    "Score",
    "Span",
    "SpecError",
    "UsageError",
    "__version__",
    "check",
    "compile",
    "load",
    "load_file",
    "primitive_catalog",
    "read_demonstrations",
    "validate",
]

if TYPE_CHECKING:
    from hitabc.api import (
        DemonstrationFiles,
        Library,
        Run,
        check,
        compile,
        load,
        load_file,
        primitive_catalog,
        read_demonstrations,
        validate,
    )
    from hitabc.core.errors import (
        DemoError,
        Diagnostic,
        HitabError,
        LibraryError,
        RunError,
        Span,
        SpecError,
        UsageError,
    )
    from hitabc.learning.score import Score
    from hitabc.model.check import CheckResult


def __getattr__(name: str) -> Any:
    # Each name is looked up in a fixed module, imported on first use (no name from outside
    # chooses what is imported).
    module: ModuleType
    if name in _API:
        from hitabc import api

        module = api
    elif name in _ERRORS:
        from hitabc.core import errors

        module = errors
    elif name == "CheckResult":
        from hitabc.model import check

        module = check
    elif name == "Score":
        from hitabc.learning import score

        module = score
    else:
        raise AttributeError(f"module 'hitabc' has no attribute {name!r}")
    value = getattr(module, name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
