"""Library files: every shipped spec's compiled library matches the JSON Schema, trained
libraries do too, saving is canonical, and loading refuses every kind of bad file with a
LibraryError that says what is wrong (never a Python exception of another kind)."""

from __future__ import annotations

import contextlib
import copy
import json
from functools import cache
from pathlib import Path
from typing import Any

import jsonschema
import pytest
from conftest import ROOT, SPECS, rel_id
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hitabc.compiler import compile_program
from hitabc.core.errors import LibraryError
from hitabc.core.vocabulary import LIBRARY_VERSION
from hitabc.library import MAX_DEPTH, dumps, load_library, parse_library, save_library
from hitabc.model.check import load_valid

SCHEMA_PATH = ROOT / "hitabc" / "library" / "schemas" / "library.schema.json"
COLUMN = ROOT / "specs" / "formations" / "column.hitab"


@cache
def validator() -> jsonschema.Draft202012Validator:
    schema = json.loads(SCHEMA_PATH.read_text(encoding="utf-8"))
    jsonschema.Draft202012Validator.check_schema(schema)
    return jsonschema.Draft202012Validator(schema)


@cache
def _compiled(path: Path) -> str:
    return dumps(compile_program(load_valid([str(path)]).program))


def compiled(path: Path = COLUMN) -> dict[str, Any]:
    return json.loads(_compiled(path))


def schema_errors(doc: Any) -> list[str]:
    return [e.message for e in validator().iter_errors(doc)]


def refusal(doc: Any, tmp_path: Path) -> LibraryError:
    path = tmp_path / "lib.json"
    path.write_text(json.dumps(doc), encoding="utf-8")
    with pytest.raises(LibraryError) as info:
        load_library(path)
    return info.value


# ---- the schema ----------------------------------------------------------------------------
@pytest.mark.parametrize("path", SPECS, ids=rel_id)
def test_every_shipped_spec_compiles_to_a_library_the_schema_accepts(path: Path) -> None:
    assert schema_errors(compiled(path)) == []


def trained(lib: dict[str, Any]) -> dict[str, Any]:
    """The column library as the trainer leaves it: a constant slot, a tree slot with the
    arrays hitabc/learning/learners.py writes, the record of the training."""
    lib = copy.deepcopy(lib)
    lib["kind"] = "trained"
    lib["training"] = {"learner": "tree", "seed": 0, "samples": {"GotoAvoid": 3}}
    slots = lib["behaviors"]["GotoAvoid"]["transitions"]
    slots["Start"] = {
        "source": "trained",
        "learner": "constant",
        "classes": ["MoveToward"],
        "options": {},
        "inputs": [],
        "samples": 1,
    }
    slots["MoveToward"] = {
        "source": "trained",
        "learner": "tree",
        "classes": ["MoveToward", "Done"],
        "inputs": [{"feature": 0, "transform": "identity"}],
        "samples": 2,
        "options": {"criterion": "entropy"},
        "children_left": [1, -1, -1],
        "children_right": [2, -1, -1],
        "feature": [0, -1, -1],
        "threshold": [1.6, 0.0, 0.0],
        "node_class": [0, 1, 0],
        "node_samples": [2, 1, 1],
    }
    return lib


def test_a_trained_library_matches_the_schema_and_loads(tmp_path: Path) -> None:
    lib = trained(compiled())
    assert schema_errors(lib) == []
    save_library(lib, tmp_path / "trained.json")
    assert load_library(tmp_path / "trained.json") == lib


def test_a_compiled_library_may_not_carry_trained_slots_or_extra_fields() -> None:
    lib = trained(compiled())
    lib["kind"] = "compiled"
    assert schema_errors(lib)
    lib = compiled()
    lib["surprise"] = 1
    assert schema_errors(lib)


def test_the_schema_refuses_a_malformed_condition_and_a_bad_member() -> None:
    lib = compiled(ROOT / "specs" / "formations" / "trainer" / "column.hitab")
    rules = lib["behaviors"]["FormCol"]["transitions"]["Start"]["rules"]
    rules[0]["when"] = {"op": "<", "args": [{"feature": 0}]}
    assert schema_errors(lib)
    lib = compiled()
    joint = next(s for i in lib["instances"] for s in i["states"] if s["kind"] == "joint")
    joint["members"][0] = "continue"
    assert schema_errors(lib)


# ---- saving ----------------------------------------------------------------------------
def test_saving_is_canonical_and_loading_gives_back_the_same_library(tmp_path: Path) -> None:
    lib = compiled()
    save_library(lib, tmp_path / "a.json")
    shuffled = dict(reversed(list(lib.items())))
    save_library(shuffled, tmp_path / "b.json")
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()
    assert load_library(tmp_path / "a.json") == lib


def test_saving_over_a_directory_is_refused_and_leaves_no_temporary_file(tmp_path: Path) -> None:
    from hitabc.core.fileio import OutputError

    (tmp_path / "lib.json").mkdir()
    with pytest.raises(OutputError):
        save_library(compiled(), tmp_path / "lib.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib.json"]


# ---- what loading refuses -----------------------------------------------------------------
def _set(doc: dict[str, Any], key: str, value: Any) -> dict[str, Any]:
    doc[key] = value
    return doc


def _drop(doc: dict[str, Any], key: str) -> dict[str, Any]:
    del doc[key]
    return doc


def _first_state(doc: dict[str, Any], kind: str) -> dict[str, Any]:
    return next(s for i in doc["instances"] for s in i["states"] if s["kind"] == kind)


def _dangle_state(doc: dict[str, Any]) -> dict[str, Any]:
    _first_state(doc, "behavior")["instance"] = 99
    return doc


def _dangle_member(doc: dict[str, Any]) -> dict[str, Any]:
    joint = _first_state(doc, "joint")
    joint["members"] = [99 if isinstance(m, int) else m for m in joint["members"]]
    return doc


def _float_member(doc: dict[str, Any]) -> dict[str, Any]:
    joint = _first_state(doc, "joint")
    joint["members"] = [0.5 if isinstance(m, int) else m for m in joint["members"]]
    return doc


def _dangle_entry(doc: dict[str, Any]) -> dict[str, Any]:
    doc["entries"]["Column"] = len(doc["instances"])
    return doc


def _bool_id(doc: dict[str, Any]) -> dict[str, Any]:
    doc["instances"][1]["id"] = True
    return doc


def _unknown_behavior(doc: dict[str, Any]) -> dict[str, Any]:
    doc["instances"][1]["behavior"] = ["FormCol"]
    return doc


BAD_DOCS = {
    "unknown format": (lambda d: _set(d, "format", "something-else"), "not a hitabc library"),
    "unknown version": (
        lambda d: _set(d, "version", LIBRARY_VERSION + 1),
        f"version {LIBRARY_VERSION + 1} is not supported",
    ),
    "version as a string": (lambda d: _set(d, "version", "1"), "version '1' is not supported"),
    "version as a boolean": (lambda d: _set(d, "version", True), "is not supported"),
    "unknown kind": (lambda d: _set(d, "kind", "frozen"), "unknown library kind 'frozen'"),
    "behaviors of the wrong type": (
        lambda d: _set(d, "behaviors", []),
        "field 'behaviors' is missing or not an object",
    ),
    "instances of the wrong type": (
        lambda d: _set(d, "instances", {}),
        "field 'instances' is missing or not an array",
    ),
    "missing instances": (lambda d: _drop(d, "instances"), "field 'instances' is missing"),
    "missing entries": (lambda d: _drop(d, "entries"), "field 'entries' is missing"),
    "a dangling state reference": (_dangle_state, "refers to instance 99, which does not exist"),
    "a dangling joint member": (_dangle_member, "refers to instance 99, which does not exist"),
    "a joint member that is no instance": (_float_member, "refers to instance 0.5"),
    "a dangling entry": (_dangle_entry, "entry 'Column' refers to a missing instance"),
    "an id that is a boolean": (_bool_id, "id must equal its position"),
    "a behavior name that is a list": (_unknown_behavior, "unknown behavior"),
    "a top-level array": (lambda d: [d], "a library is a JSON object"),
}


@pytest.mark.parametrize("case", sorted(BAD_DOCS))
def test_loading_refuses_a_malformed_library(case: str, tmp_path: Path) -> None:
    mutate, message = BAD_DOCS[case]
    err = refusal(mutate(compiled()), tmp_path)
    assert message in str(err), str(err)
    assert err.diagnostics[0].code == "E050"


def test_a_library_of_another_version_tells_the_user_to_recompile(tmp_path: Path) -> None:
    err = refusal(_set(compiled(), "version", 2), tmp_path)
    d = err.diagnostics[0]
    assert "this hitabc reads version 1" in d.message
    assert "recompile" in d.hint and "hitabc compile" in d.hint


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity", "1e999", "-1e999"])
def test_loading_refuses_non_finite_numbers(token: str, tmp_path: Path) -> None:
    text = _compiled(COLUMN).replace('"version": 1', f'"version": 1, "x": {token}', 1)
    (tmp_path / "lib.json").write_text(text, encoding="utf-8")
    with pytest.raises(LibraryError, match="not allowed|not finite"):
        load_library(tmp_path / "lib.json")


@pytest.mark.parametrize("depth", [MAX_DEPTH + 5, 10_000, 100_000])
def test_loading_refuses_deep_nesting_without_recursion_error(depth: int, tmp_path: Path) -> None:
    nested = "[" * depth + "]" * depth
    text = _compiled(COLUMN).replace('"targets": {', f'"deep": {nested}, "targets": {{', 1)
    (tmp_path / "lib.json").write_text(text, encoding="utf-8")
    with pytest.raises(LibraryError, match=f"nests deeper than {MAX_DEPTH} levels"):
        load_library(tmp_path / "lib.json")


def test_loading_refuses_text_that_is_not_utf8(tmp_path: Path) -> None:
    (tmp_path / "lib.json").write_bytes(_compiled(COLUMN).encode("utf-8") + b"\xff\xfe")
    with pytest.raises(LibraryError, match="not UTF-8"):
        load_library(tmp_path / "lib.json")


def test_loading_points_at_the_place_json_breaks(tmp_path: Path) -> None:
    (tmp_path / "lib.json").write_text(
        '{\n  "format": "hitabc-library",\n  oops\n}', encoding="utf-8"
    )
    with pytest.raises(LibraryError, match="not valid JSON") as info:
        load_library(tmp_path / "lib.json")
    assert info.value.diagnostics[0].span.line == 3


def test_loading_a_directory_or_a_missing_file_is_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(LibraryError, match="is a directory"):
        load_library(tmp_path)
    with pytest.raises(LibraryError, match="no such file"):
        load_library(tmp_path / "absent.json")


# ---- no malformed document gets past loading as anything but a LibraryError -----------------
json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-3, 200)
    | st.text(max_size=5)
    | st.sampled_from(["done", "Start", "FormCol", "kind", "behavior"]),
    lambda inner: (
        st.lists(inner, max_size=3)
        | st.dictionaries(
            st.sampled_from(["kind", "name", "instance", "members", "id", "x"]), inner, max_size=3
        )
    ),
    max_leaves=8,
)


def _paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix]
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


COLUMN_PATHS = _paths(json.loads(_compiled(COLUMN)))[1:]


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(where=st.sampled_from(COLUMN_PATHS), value=json_values)
def test_any_one_value_replaced_loads_or_is_a_library_error(
    where: tuple[Any, ...], value: Any
) -> None:
    doc = compiled()
    node = doc
    for key in where[:-1]:
        node = node[key]
    node[where[-1]] = value
    with contextlib.suppress(LibraryError):
        parse_library(json.dumps(doc))


# ---- the documented example is what the compiler writes ------------------------------------
def test_the_example_in_docs_is_what_the_compiler_writes(tmp_path: Path) -> None:
    doc = (ROOT / "docs" / "library-format.md").read_text(encoding="utf-8")
    spec = doc.split("```hitab\n", 1)[1].split("```", 1)[0]
    shown = json.loads(doc.split("```json\n", 1)[1].split("```", 1)[0])
    (tmp_path / "pair.hitab").write_text(spec, encoding="utf-8")
    lib = compile_program(load_valid([str(tmp_path / "pair.hitab")]).program)
    assert schema_errors(shown) == []
    for field in ("sources", "hitabc_version"):
        lib.pop(field), shown.pop(field)
    assert lib == shown
