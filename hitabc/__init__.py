"""hitabc: a language and toolchain for HiTAB, hierarchical training of agent behaviors.

The Python API (docs/api.md) is at the package root::

    import hitabc
    lib = hitabc.compile(["specs/formations/formations.hitab"])
    trained = lib.train("specs/formations/demos")
    run = trained.run("Column", agents={"Mid": 10}, seed=0, steps=3000)

Names are imported when first used, so that `import hitabc` (and the command line) stays
cheap."""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from hitabc.core.version import __version__

#: Public name -> the module that defines it.
_EXPORTS = {
    "check": "hitabc.api",
    "compile": "hitabc.api",
    "load": "hitabc.api",
    "read_demonstrations": "hitabc.api",
    "primitive_catalog": "hitabc.api",
    "Library": "hitabc.api",
    "Run": "hitabc.api",
    "DemonstrationFiles": "hitabc.api",
    "CheckResult": "hitabc.model.check",
    "Score": "hitabc.learning.score",
    "Diagnostic": "hitabc.core.errors",
    "Span": "hitabc.core.errors",
    "HitabError": "hitabc.core.errors",
    "SpecError": "hitabc.core.errors",
    "LibraryError": "hitabc.core.errors",
    "DemoError": "hitabc.core.errors",
    "RunError": "hitabc.core.errors",
    "UsageError": "hitabc.core.errors",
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
    "primitive_catalog",
    "read_demonstrations",
]

if TYPE_CHECKING:
    from hitabc.api import (
        DemonstrationFiles,
        Library,
        Run,
        check,
        compile,
        load,
        primitive_catalog,
        read_demonstrations,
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
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'hitabc' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(__all__)
