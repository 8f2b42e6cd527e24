"""docs/architecture.md stays true: its picture is the package graph the imports make, its
layer table is the order .importlinter enforces, and it names every subpackage."""

from __future__ import annotations

import configparser
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "architecture.md"


def _graph_module():  # noqa: ANN202 - a script loaded as a module
    spec = importlib.util.spec_from_file_location(
        "package_graph", ROOT / "scripts" / "package_graph.py"
    )
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_picture_matches_the_imports() -> None:
    committed = (ROOT / "docs" / "architecture.dot").read_text(encoding="utf-8")
    assert committed == _graph_module().dot(), "run: python scripts/package_graph.py --write"


def _contract_layers() -> list[str]:
    config = configparser.ConfigParser()
    config.read(ROOT / ".importlinter")
    layers = config["importlinter:contract:layers"]["layers"].split()
    return [name.removeprefix("hitabc.") for name in layers]


def test_the_layer_table_is_the_enforced_order() -> None:
    rows = re.findall(r"^\| \d+ \| `hitabc\.(\w+)` \|", DOC.read_text(encoding="utf-8"), re.M)
    assert rows == _contract_layers()
    assert tuple(rows) == _graph_module().LAYERS


def test_every_subpackage_is_a_layer() -> None:
    found = {p.parent.name for p in (ROOT / "hitabc").glob("*/__init__.py")}
    # __main__ is `python -m hitabc`, the command line's entry point, not a phase.
    found |= {
        p.stem for p in (ROOT / "hitabc").glob("*.py") if p.stem not in ("__init__", "__main__")
    }
    assert found - {"grammars"} == set(_contract_layers())
