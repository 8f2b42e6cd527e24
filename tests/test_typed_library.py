"""Outside hitabc/library no code reads a library as JSON (issue 18): every phase after the
compiler reads the typed objects of hitabc.library. Checked on the syntax trees of hitabc/ and
runtime/: nothing outside the library package turns a library object back into JSON
(`.to_json()`), nor reads the JSON a typed object keeps only to write it back; and every field
of the library's classes is typed, but for the few kept as written."""

from __future__ import annotations

import ast
import dataclasses
import inspect
from pathlib import Path

import pytest

from hitabc.library import base, model, nodes, scenario_data, slots

ROOT = Path(__file__).resolve().parent.parent
LIBRARY = ROOT / "hitabc" / "library"

#: `.to_json()` calls outside the library that are not of a library object: (module, receiver).
TO_JSON_ALLOWED = {("hitabc/core/diagnostics.py", "d")}  # a Diagnostic's JSON report
#: Fields that hold JSON as it was written, for `to_json` to write back; read by no module
#: outside the library (the test below checks the attribute names).
KEPT_AS_WRITTEN = {
    ("Slot", "model"),  # the learner's fields; readers use Slot.arrays (typed)
    ("Slot", "options"),  # the learner's options, written back
    ("Training", "record"),  # readers use Training.samples, .learner, .options, .seed, .sources
    ("Scenario", "written"),  # readers use the scenario's typed fields
}
#: Attributes that reach JSON kept as written (not a method call of that name).
RAW_ATTRIBUTES = {"model", "record", "written"}


def _sources() -> list[Path]:
    paths = {
        p.resolve() for p in [*(ROOT / "hitabc").rglob("*.py"), *(ROOT / "runtime").rglob("*.py")]
    }
    return sorted(p for p in paths if LIBRARY not in p.parents)


def json_reads(text: str) -> list[tuple[str, str]]:
    """(what, receiver) of every `.to_json()` call and every read of an attribute in
    RAW_ATTRIBUTES that is not a call of a method of that name."""
    tree = ast.parse(text)
    called = {id(n.func) for n in ast.walk(tree) if isinstance(n, ast.Call)}
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            if node.func.attr == "to_json":
                found.append(("to_json", ast.unparse(node.func.value)))
        elif (
            isinstance(node, ast.Attribute)
            and node.attr in RAW_ATTRIBUTES
            and id(node) not in called
            and not (isinstance(node.value, ast.Name) and node.value.id == "hitabc")
        ):
            found.append((node.attr, ast.unparse(node.value)))
    return found


def test_the_scan_finds_what_it_looks_for() -> None:
    text = (
        "b = lib.to_json()['behaviors']\n"
        "n = slot.model['children_left']\n"
        "s = library.training.record.get('seed')\n"
        "writer.record(engine)\n"
        "import hitabc.model\n"
    )
    assert json_reads(text) == [
        ("to_json", "lib"),
        ("model", "slot"),
        ("record", "library.training"),
    ]


def test_no_module_outside_the_library_reads_library_json() -> None:
    sources = _sources()
    assert any(p.parent.name == "runtime" for p in sources) and len(sources) > 50
    found = set()
    for path in sources:
        rel = path.relative_to(ROOT).as_posix() if ROOT in path.parents else path.as_posix()
        for what, receiver in json_reads(path.read_text(encoding="utf-8")):
            if (rel, receiver) not in TO_JSON_ALLOWED:
                found.add(f"{rel}: {receiver}.{what}")
    assert sorted(found) == []


def _library_classes() -> list[type]:
    out = []
    for module in (base, model, nodes, slots, scenario_data):
        for _, cls in inspect.getmembers(module, inspect.isclass):
            if dataclasses.is_dataclass(cls) and cls.__module__ == module.__name__:
                out.append(cls)
    return out


@pytest.mark.parametrize("cls", _library_classes(), ids=lambda c: c.__name__)
def test_library_fields_are_typed(cls: type) -> None:
    untyped = [
        f.name
        for f in dataclasses.fields(cls)
        if ("Frozen" in str(f.type) or "Any" in str(f.type))
        and (cls.__name__, f.name) not in KEPT_AS_WRITTEN
    ]
    assert untyped == []


def test_the_fields_kept_as_written_exist() -> None:
    classes = {c.__name__: c for c in _library_classes()}
    for name, field in KEPT_AS_WRITTEN:
        assert field in {f.name for f in dataclasses.fields(classes[name])}
        assert field in RAW_ATTRIBUTES or (name, field) == ("Slot", "options")


def test_a_shipped_library_is_typed_through_and_writes_back_what_it_read() -> None:
    from hitabc.compiler.pipeline import compile_specs
    from hitabc.library.model import LibraryData
    from hitabc.library.nodes import Const, FeatureAt, Op
    from hitabc.library.scenario_data import Criterion, CriterionOp, Field, Placement

    data, _ = compile_specs([str(ROOT / "specs" / "formations" / "formations.hitab")])
    trainer, _ = compile_specs(
        [str(ROOT / "specs" / "formations" / "trainer" / "formations.hitab")]
    )
    for lib in (data, trainer):
        doc = lib.to_json()
        assert LibraryData.from_json(doc).to_json() == doc
    conditions = [
        r.when for _, _, slot in trainer.iter_slots() for r in slot.rules if r.when is not None
    ]
    assert conditions and all(isinstance(c, Const | FeatureAt | Op) for c in conditions)
    scenarios = data.scenario_table()
    assert scenarios
    for sc in scenarios.values():
        assert sc.field is None or isinstance(sc.field, Field)
        assert all(isinstance(p, Placement) for p in sc.place.values())
        assert sc.success is not None and isinstance(sc.success, Criterion.__args__)
        if isinstance(sc.success, CriterionOp):
            assert all(isinstance(a, Criterion.__args__) for a in sc.success.args)
