"""The command line is a thin face over the Python API (issue 18): its modules import only
click, the standard library, the API (hitabc.api), the base (hitabc.core) and each other;
the editor's commands import hitabc.editor too, and the studio's hitabc.studio (their
servers and the formatter sit beside the API, not under it). And the API prints nothing and
exits nowhere: its errors are exceptions. Both checked on the syntax trees, every import
counted (those under TYPE_CHECKING and inside functions too)."""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
CLI = sorted((ROOT / "hitabc" / "cli").glob("*.py"))
API = sorted((ROOT / "hitabc" / "api").glob("*.py"))

#: What every CLI module may import from hitabc.
ALLOWED = ("hitabc.api", "hitabc.core", "hitabc.cli")
#: What a few may import besides (docs/architecture.md, "Rules the tree keeps").
EXTRA = {"editor_commands.py": ("hitabc.editor",), "studio_commands.py": ("hitabc.studio",)}
#: Packages outside the standard library a CLI module may import.
THIRD_PARTY = {"click"}


def imported(text: str) -> list[str]:
    """Every module an import statement of `text` names (ImportFrom: its module)."""
    out = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append(node.module)
    return out


def refused(name: str, modules: list[str]) -> list[str]:
    allowed = ALLOWED + EXTRA.get(name, ())
    out = []
    for m in modules:
        top = m.split(".")[0]
        if top == "hitabc":
            if m != "hitabc" and not any(m == a or m.startswith(a + ".") for a in allowed):
                out.append(m)
        elif top not in sys.stdlib_module_names and top not in THIRD_PARTY:
            out.append(m)
    return out


def test_the_check_refuses_what_it_should() -> None:
    text = "from hitabc.runtime.simulate import simulate\nimport numpy\nimport json\n"
    assert refused("run_commands.py", imported(text)) == ["hitabc.runtime.simulate", "numpy"]
    assert refused("studio_commands.py", ["hitabc.studio.server"]) == []
    assert refused("run_commands.py", ["hitabc.studio.server", "hitabc.apix"]) == [
        "hitabc.studio.server",
        "hitabc.apix",
    ]


@pytest.mark.parametrize("path", CLI, ids=[p.name for p in CLI])
def test_a_command_module_imports_only_the_api(path: Path) -> None:
    assert refused(path.name, imported(path.read_text(encoding="utf-8"))) == []


def _prints_or_exits(text: str) -> list[str]:
    found = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Call):
            fn = node.func
            name = (
                fn.id
                if isinstance(fn, ast.Name)
                else fn.attr
                if isinstance(fn, ast.Attribute)
                else ""
            )
            if name in ("print", "exit", "_exit", "echo", "secho"):
                found.append(f"line {node.lineno}: {name}()")
        elif isinstance(node, ast.Raise) and node.exc is not None:
            exc = node.exc.func if isinstance(node.exc, ast.Call) else node.exc
            if isinstance(exc, ast.Name) and exc.id in ("SystemExit", "KeyboardInterrupt"):
                found.append(f"line {node.lineno}: raise {exc.id}")
        if isinstance(node, ast.Import | ast.ImportFrom):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
            )
            found += [
                f"line {node.lineno}: imports {n}" for n in names if n.split(".")[0] == "click"
            ]
    return found


def test_the_scan_of_the_api_finds_prints_and_exits() -> None:
    text = "import click\nprint(1)\nsys.exit(2)\nraise SystemExit(1)\n"
    assert len(_prints_or_exits(text)) == 4


@pytest.mark.parametrize("path", API, ids=[p.name for p in API])
def test_the_api_neither_prints_nor_exits(path: Path) -> None:
    assert _prints_or_exits(path.read_text(encoding="utf-8")) == []


def test_every_module_is_scanned() -> None:
    assert len(CLI) >= 10 and len(API) >= 5
