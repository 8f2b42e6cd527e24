"""The Python API (docs/api.md). Its root names are re-exported at the package root
(`hitabc.compile`, `hitabc.Library`, ...) and defined in `hitabc.api.library`; what the
commands report beyond them is in `training`, `running`, `evaluation` and `demonstrating`.
Every command of the CLI is a call of this package. Names are imported when first used, so
that a command pays only for the phases it needs."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

#: The names of hitabc.api.library that this package re-exports.
NAMES = (
    "DemonstrationFiles",
    "Library",
    "Run",
    "check",
    "compile",
    "image",
    "load",
    "load_file",
    "primitive_catalog",
    "read_demonstrations",
    "validate",
)

__all__ = [
    "DemonstrationFiles",
    "GraphvizError",
    "Library",
    "Run",
    "check",
    "compile",
    "image",
    "load",
    "load_file",
    "primitive_catalog",
    "read_demonstrations",
    "validate",
]

if TYPE_CHECKING:
    from hitabc.api.library import (
        DemonstrationFiles,
        Library,
        Run,
        check,
        compile,
        image,
        load,
        load_file,
        primitive_catalog,
        read_demonstrations,
        validate,
    )
    from hitabc.render.dot import GraphvizError


def __getattr__(name: str) -> Any:
    # Each name is looked up in a fixed module, imported on first use.
    if name == "GraphvizError":
        from hitabc.render import dot

        value: Any = dot.GraphvizError
    elif name in NAMES:
        from hitabc.api import library

        value = getattr(library, name)
    else:
        raise AttributeError(f"module 'hitabc.api' has no attribute {name!r}")
    globals()[name] = value
    return value
