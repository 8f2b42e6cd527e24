"""The shape of the package's code: no module over 500 lines, no function over 60 (issue 18).
The runtime is a folder of its own at the top (hitabc/runtime links to it): it is measured too."""

from __future__ import annotations

import ast
import os
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "hitabc"
MAX_MODULE_LINES = 500
MAX_FUNCTION_LINES = 60


def _modules() -> list[tuple[str, Path]]:
    out = []
    for folder, _dirs, files in os.walk(PACKAGE, followlinks=True):  # the runtime is a link
        for name in files:
            path = Path(folder) / name
            if name.endswith(".py") and "__pycache__" not in path.parts:
                out.append((path.relative_to(PACKAGE).as_posix(), path))
    return sorted(out)


MODULES = _modules()


def test_the_runtime_is_measured() -> None:
    assert any(rel.startswith("runtime/") for rel, _ in MODULES)


def _long_functions(tree: ast.AST) -> list[str]:
    long = []
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            length = (node.end_lineno or node.lineno) - node.lineno + 1
            if length > MAX_FUNCTION_LINES:
                long.append(f"{node.name} (line {node.lineno}): {length} lines")
    return long


@pytest.mark.parametrize(("rel", "path"), MODULES, ids=[rel for rel, _ in MODULES])
def test_module_and_function_size(rel: str, path: Path) -> None:
    text = path.read_text(encoding="utf-8")
    lines = len(text.splitlines())
    assert lines <= MAX_MODULE_LINES, f"{rel}: {lines} lines (most {MAX_MODULE_LINES})"
    assert _long_functions(ast.parse(text)) == [], rel
