"""DOT and text rendering: golden files for the paper's column HFAs, a behavior with authored
transitions, a trained library and the Column hierarchy; shapes as in the paper's Figure 6;
conditions printed back as text that parses to the same condition; `hitabc render` and
`hitabc tree`, with and without Graphviz.

Regenerate the golden files after an intended change with
    HITABC_UPDATE_GOLDEN=1 .venv/bin/python -m pytest tests/test_render.py
and review the diff."""

from __future__ import annotations

import copy
import json
import os
import re
import shutil
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from conftest import ROOT, run_cli, typed
from hypothesis import given, settings
from hypothesis import strategies as st

from hitabc.compiler import compile_program
from hitabc.compiler.conditions import condition_to_json
from hitabc.core.errors import UsageError
from hitabc.library.model import Slot
from hitabc.model.check import load_valid
from hitabc.render import (
    condition_text,
    register_learner_edges,
    render_behavior,
    render_hierarchy,
    render_tree,
    slot_edges,
)
from hitabc.render.dot import LEARNER_EDGES
from hitabc.syntax import parse_source

GOLDEN = ROOT / "tests" / "golden" / "render"
FORMATIONS = ROOT / "specs" / "formations"
COLUMN = FORMATIONS / "column.hitab"
AUTHORED = GOLDEN / "authored.hitab"
HAVE_DOT = shutil.which("dot") is not None


@cache
def _library_text(path: Path) -> str:
    return json.dumps(compile_program(load_valid([str(path)]).program))


def library(path: Path = COLUMN) -> dict[str, Any]:
    return json.loads(_library_text(path))


def trained_column() -> dict[str, Any]:
    """The column library with GotoAvoid trained: a constant Start, a tree for MoveToward."""
    lib = library()
    lib["kind"] = "trained"
    slots = lib["behaviors"]["GotoAvoid"]["transitions"]
    slots["Start"] = {"source": "trained", "learner": "constant", "classes": ["MoveToward"]}
    slots["MoveToward"] = {
        "source": "trained",
        "learner": "tree",
        "classes": ["MoveToward", "Done"],
        "inputs": [{"feature": 0, "transform": "identity"}],
        "children_left": [1, -1, -1],
        "children_right": [2, -1, -1],
        "feature": [0, -1, -1],
        "threshold": [1.6, 0.0, 0.0],
        "node_class": [0, 1, 0],
    }
    return lib


def check_golden(name: str, text: str) -> None:
    path = GOLDEN / name
    if os.environ.get("HITABC_UPDATE_GOLDEN"):
        path.write_text(text, encoding="utf-8")
    hint = f"{name} differs; if the change is intended, run with HITABC_UPDATE_GOLDEN=1"
    assert path.exists(), hint
    assert text == path.read_text(encoding="utf-8"), hint


CASES = {
    "FormCol.dot": lambda: render_behavior(typed(library()), "FormCol"),
    "AlignTailCol.dot": lambda: render_behavior(typed(library()), "AlignTailCol"),
    "GotoAvoid.dot": lambda: render_behavior(typed(library()), "GotoAvoid"),
    "Approach.dot": lambda: render_behavior(typed(library(AUTHORED)), "ApproachBase"),
    "GotoAvoid-trained.dot": lambda: render_behavior(typed(trained_column()), "GotoHead"),
    "Column-hierarchy.dot": lambda: render_hierarchy(typed(library()), "Column"),
    "Column-tree.txt": lambda: render_tree(typed(library()), "Column"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_golden(name: str) -> None:
    check_golden(name, CASES[name]())


# ---- what the drawings say ---------------------------------------------------------------
NODE = re.compile(r'^  "(?P<id>[^"]+)" \[shape="?(?P<shape>\w+)"?, label="(?P<label>[^"]*)"', re.M)
EDGE = re.compile(r'^  "(?P<src>[^"]+)" -> "(?P<dst>[^"]+)"(?: \[(?P<attrs>[^\]]*)\])?;', re.M)


def nodes(dot: str) -> dict[str, tuple[str, str]]:
    return {m["id"]: (m["shape"], m["label"]) for m in NODE.finditer(dot)}


def edges(dot: str) -> list[tuple[str, str, str]]:
    return [(m["src"], m["dst"], m["attrs"] or "") for m in EDGE.finditer(dot)]


def test_formcol_is_drawn_as_in_figure_6() -> None:
    got = nodes(render_behavior(typed(library()), "FormCol"))
    assert got["AlignTailCol"] == ("ellipse", "AlignTailCol (Goal)")
    assert got["FaceAway"] == ("hexagon", "FaceAway (T)")
    assert got["FormLine"] == ("ellipse", "FormLine (Goal)")
    assert got["Done"] == ("hexagon", "Done")
    assert got["Start"][0] == "circle"
    line = nodes(render_behavior(typed(library()), "FormLine"))
    assert line["MoveMids"] == ("hexagon", "MoveMids (T, H)")
    assert line["SpreadMids"] == ("hexagon", "SpreadMids (T, H)")
    assert line["FinishLine"] == ("ellipse", "FinishLine")
    assert line["FaceGoal"] == ("hexagon", "FaceGoal (Goal)")


def test_untrained_states_have_no_edges_only_dashed_outlines_and_a_note() -> None:
    dot = render_behavior(typed(library()), "FormCol")
    assert all("style=invis" in attrs for _, _, attrs in edges(dot))
    states = library()["behaviors"]["FormCol"]["states"]
    assert dot.count('style="dashed"') == len(states) - 1  # all but Done wait to be learned
    assert "learned from demonstration" in dot


def test_agent_hfas_show_atomic_states_with_their_bound_targets() -> None:
    got = nodes(render_behavior(typed(library()), "GotoHead"))
    assert got["MoveToward"] == ("ellipse", "MoveToward (H)")
    labelled = nodes(render_behavior(typed(library()), "SpreadBetween"))
    assert labelled["Centre"] == ("ellipse", "Centre\\nMoveToMidpointOn (CF, SCF, T, H)")


def test_authored_edges_are_numbered_by_priority_and_labelled_with_conditions() -> None:
    dot = render_behavior(typed(library(AUTHORED)), "ApproachBase")
    got = [(s, d, a) for s, d, a in edges(dot) if s == "Go"]
    assert got == [
        ("Go", "Wait", 'label="1. Obstacle"'),
        ("Go", "Turn", 'label="2. not (AngleTo(Base) > -20\\nand AngleTo(Base) < 20)"'),
        ("Go", "Done", 'label="3. DistanceTo(Base) - 1.5 < 0.1 * (2 + DistanceTo(Base))"'),
    ]


def test_trained_slots_render_through_their_learner() -> None:
    lib = trained_column()
    slots = lib["behaviors"]["GotoAvoid"]["transitions"]
    assert slot_edges(Slot.from_json(slots["Start"]), ["DistanceTo(H)"], "Start") == [
        ("MoveToward", "always")
    ]
    assert slot_edges(Slot.from_json(slots["MoveToward"]), ["DistanceTo(H)"], "MoveToward") == [
        ("Done", "DistanceTo(H) <= 1.6")
    ]  # the leaf that stays is not drawn
    assert slot_edges(Slot.from_json({"source": "learn"}), [], "Start") is None


def test_a_learner_without_a_renderer_draws_the_states_it_can_choose() -> None:
    slot = {"source": "trained", "learner": "svm", "classes": ["Go", "Done"]}
    assert slot_edges(Slot.from_json(slot), [], "Go") == [("Done", "learned (svm)")]
    saved = dict(LEARNER_EDGES)
    try:
        register_learner_edges("svm", lambda s, f, types, state: [("Done", "margin > 0")])
        assert slot_edges(Slot.from_json(slot), [], "Go") == [("Done", "margin > 0")]
    finally:
        LEARNER_EDGES.clear()
        LEARNER_EDGES.update(saved)


def test_a_slot_its_renderer_cannot_read_falls_back_to_its_classes() -> None:
    slot = {"source": "trained", "learner": "tree", "classes": ["Go", "Done"]}  # no arrays
    assert slot_edges(Slot.from_json(slot), [], "Go") == [("Done", "learned (tree)")]


def test_knn_slots_read_as_hitabc_explain_reads_them() -> None:
    slot = {
        "source": "trained",
        "learner": "knn",
        "classes": ["Go", "Done"],
        "k": 3,
        "samples": 4,
        "labels": [0, 1, 1, 0],
        "inputs": [],
    }
    ways = slot_edges(Slot.from_json(slot), [], "Go")
    assert ways is not None and [t for t, _ in ways] == ["Done"]


def test_a_tree_slot_from_the_real_learner_renders() -> None:
    pytest.importorskip("sklearn")
    import numpy as np

    from hitabc.learning.learners import fit_slot

    slot = fit_slot(
        np.array([[0.5], [3.0], [2.5], [0.2]]),
        ["Done", "MoveToward", "MoveToward", "Done"],
        ["Start", "MoveToward", "Done"],
        ["number"],
    )
    ways = slot_edges(Slot.from_json(slot), ["DistanceTo(H)"], "Start")
    assert ways is not None and {t for t, _ in ways} == {"Done", "MoveToward"}
    assert all("DistanceTo(H)" in cond for _, cond in ways)


def test_a_behavior_compiled_with_several_bindings_is_drawn_as_declared() -> None:
    lib = library()
    lib["entries"].pop("AlignFront")
    got = nodes(render_behavior(typed(lib), "AlignFront"))
    assert got["TurnToward"] == ("ellipse", "TurnToward (X)")
    assert 'label="AlignFront (X)"' in render_behavior(typed(lib), "AlignFront")


def test_an_unknown_name_is_a_usage_error_with_a_suggestion() -> None:
    with pytest.raises(UsageError, match="did you mean 'FormCol'"):
        render_behavior(typed(library()), "FormColl")


def test_output_does_not_depend_on_instance_numbering() -> None:
    """The four-formation library numbers its instances differently; FormCol reads alike."""
    alone = render_behavior(typed(library()), "FormCol")
    together = render_behavior(typed(library(FORMATIONS / "formations.hitab")), "FormCol")
    assert alone == together
    assert render_hierarchy(typed(library()), "Column") == render_hierarchy(
        typed(library(FORMATIONS / "formations.hitab")), "Column"
    )


def test_the_hierarchy_names_joint_members_per_group_and_the_controller_groups() -> None:
    dot = render_hierarchy(typed(library()))
    got = nodes(dot)
    assert got["j:MoveMids(T, H)"] == ("hexagon", "MoveMids (T, H)")
    assert got["i:FormCol(A=Goal)"] == ("ellipse", "FormCol (Goal)")
    assert got["g:Line.1"] == ("box", "group 1 Tail: Robot")
    joint_edges = {(d, a) for s, d, a in edges(dot) if s == "j:MoveMids(T, H)"}
    assert joint_edges == {
        ("done", 'label="Head"'),
        ("i:MoveAwaySome(X=CM, Y=H)", 'label="Tail: CreateSpace"'),
        ("i:MoveBetweenAvoid(X=T, Y=H)", 'label="Mid"'),
    }
    assert ("c:Line", "i:FormCol(A=Goal)", 'label="runs", style="dashed"') in edges(dot)


def test_the_tree_lists_joint_members_per_group_with_aliases() -> None:
    text = render_tree(typed(library()))
    assert text.startswith("Column = FormCol(A=Goal)\n")
    assert "── joint MoveMids(T, H)\n" in text
    for line in (
        "Head: Done",
        "Tail: CreateSpace = MoveAwaySome(X=CM, Y=H)",
        "Mid: MoveBetweenAvoid(X=T, Y=H)",
        "Tail: GotoHead = GotoAvoid(X=H)",
        "Mid: AlignLike(X=H) (see above)",
    ):
        assert line in text


# ---- conditions round-trip through text ----------------------------------------------------
FEATURES = ["DistanceTo(X)", "Obstacle"]
BINARY = ["+", "-", "*", "/", "<", "<=", ">", ">=", "==", "!=", "and", "or"]
conditions = st.recursive(
    st.builds(lambda v: {"const": v}, st.sampled_from([0.0, 1.0, 2.5, 90.0, 0.125]))
    | st.builds(lambda i: {"feature": i}, st.integers(0, len(FEATURES) - 1)),
    lambda inner: (
        st.builds(lambda op, a: {"op": op, "args": [a]}, st.sampled_from(["not", "neg"]), inner)
        | st.builds(
            lambda op, a, b: {"op": op, "args": [a, b]}, st.sampled_from(BINARY), inner, inner
        )
    ),
    max_leaves=10,
)


def parse_condition(text: str) -> dict[str, Any]:
    src = parse_source(
        "hitab 1\nbehavior B for R {\n  states S\n  features "
        + ", ".join(FEATURES)
        + f"\n  transitions {{ S -> S when {text} }}\n}}\n",
        "<cond>",
    )
    rule = src.decls[0].rules[0]
    return condition_to_json(rule.condition, FEATURES)


@settings(max_examples=200, deadline=None)
@given(conditions)
def test_a_condition_printed_as_text_parses_back_to_itself(expr: dict[str, Any]) -> None:
    assert parse_condition(condition_text(expr, FEATURES)) == expr


def test_conditions_print_with_only_the_parentheses_they_need() -> None:
    for text in [
        "DistanceTo(X) < 1.5 and Obstacle",
        "not (Obstacle or DistanceTo(X) > 2)",
        "-(DistanceTo(X) + 1) * 2 >= 0.125",
        "(Obstacle < 1) == (DistanceTo(X) < 1)",
        "DistanceTo(X) - (1 - Obstacle)",
    ]:
        assert condition_text(parse_condition(text), FEATURES) == text


# ---- hitabc render / hitabc tree --------------------------------------------------------
def test_render_prints_dot_for_a_spec_or_a_library(tmp_path: Path) -> None:
    result = run_cli("render", str(COLUMN), "--behavior", "FormCol")
    assert result.exit_code == 0, result.stderr
    assert result.stdout == (GOLDEN / "FormCol.dot").read_text(encoding="utf-8")
    lib = tmp_path / "column.json"
    assert run_cli("compile", str(COLUMN), "-o", str(lib)).exit_code == 0
    from_lib = run_cli("render", str(lib), "--behavior", "FormCol")
    assert from_lib.stdout == result.stdout


def test_render_writes_dot_and_the_hierarchy_to_a_file(tmp_path: Path) -> None:
    out = tmp_path / "h.dot"
    result = run_cli("render", str(COLUMN), "--hierarchy", "--behavior", "Column", "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert result.stdout == ""
    assert out.read_text(encoding="utf-8") == (GOLDEN / "Column-hierarchy.dot").read_text(
        encoding="utf-8"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h.dot"]


@pytest.mark.skipif(not HAVE_DOT, reason="Graphviz 'dot' is not installed")
@pytest.mark.parametrize("fmt, magic", [("svg", b"<?xml"), ("png", b"\x89PNG\r\n\x1a\n")])
def test_render_draws_images_with_graphviz(fmt: str, magic: bytes, tmp_path: Path) -> None:
    out = tmp_path / f"formcol.{fmt}"
    result = run_cli("render", str(COLUMN), "--behavior", "FormCol", "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert out.read_bytes().startswith(magic)
    if fmt == "svg":
        assert "FaceAway (T)" in out.read_text(encoding="utf-8")


@pytest.mark.skipif(not HAVE_DOT, reason="Graphviz 'dot' is not installed")
def test_render_svg_to_stdout_and_explicit_format(tmp_path: Path) -> None:
    result = run_cli("render", str(COLUMN), "--behavior", "GotoHead", "--format", "svg")
    assert result.exit_code == 0 and "<svg" in result.stdout
    out = tmp_path / "picture"
    assert (
        run_cli(
            "render", str(COLUMN), "--behavior", "GotoHead", "--format", "png", "-o", str(out)
        ).exit_code
        == 0
    )
    assert out.read_bytes()[:4] == b"\x89PNG"


def test_render_without_graphviz_says_so_and_exits_1(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    import hitabc.render.dot as dot

    monkeypatch.setattr(dot.shutil, "which", lambda name: None)
    out = tmp_path / "x.png"
    result = run_cli("render", str(COLUMN), "--behavior", "FormCol", "-o", str(out))
    assert result.exit_code == 1
    assert "Graphviz's 'dot' program was not found" in result.stderr
    assert "--format dot" in result.stderr
    assert not out.exists()
    assert run_cli("render", str(COLUMN), "--behavior", "FormCol").exit_code == 0  # dot: fine


def test_render_usage_errors(tmp_path: Path) -> None:
    assert run_cli("render", str(COLUMN)).exit_code == 2  # what to draw?
    assert (
        run_cli("render", str(COLUMN), "--behavior", "FormCol", "--format", "png").exit_code == 2
    )  # png needs -o
    assert run_cli("render", str(COLUMN), "--behavior", "FormCol", "--format", "gif").exit_code == 2
    result = run_cli("render", str(COLUMN), "--behavior", "Colum")
    assert result.exit_code == 1
    assert "error[E043]: unknown behavior 'Colum' (did you mean 'Column'?)" in result.stderr


def test_render_of_a_bad_spec_or_a_bad_library_prints_diagnostics(tmp_path: Path) -> None:
    spec = ROOT / "tests" / "corpus" / "conflicts" / "initht.hitab"
    result = run_cli("render", str(spec), "--behavior", "Column")
    assert result.exit_code == 1 and "error[E042]" in result.stderr
    assert "states   InitHT(A), Done" in result.stderr
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "hitabc-library", "version": 9}', encoding="utf-8")
    result = run_cli("render", str(bad), "--behavior", "Column")
    assert result.exit_code == 1 and "error[E050]" in result.stderr


def test_tree_prints_the_hierarchy(tmp_path: Path) -> None:
    result = run_cli("tree", str(COLUMN))
    assert result.exit_code == 0, result.stderr
    assert result.stdout == (GOLDEN / "Column-tree.txt").read_text(encoding="utf-8")
    result = run_cli("tree", str(COLUMN), "--behavior", "GotoHead")
    assert result.stdout == "GotoHead = GotoAvoid(X=H)\n├── MoveToward(H)\n└── Done\n"
    assert run_cli("tree", str(COLUMN), "--behavior", "Nope").exit_code == 1


def test_tree_of_a_library_with_several_tops_prints_each(tmp_path: Path) -> None:
    out = tmp_path / "all.json"
    assert run_cli("compile", str(FORMATIONS / "formations.hitab"), "-o", str(out)).exit_code == 0
    text = run_cli("tree", str(out)).stdout
    tops = [line for line in text.splitlines() if line and line[0] not in "│├└ "]
    assert tops == [
        "Column = FormCol(A=Goal)",
        "EchelonLeft = FormEchL(A=Goal)",
        "EchelonRight = FormEchR(A=Goal)",
        "Row = FormRow(A=Goal)",
    ]


@pytest.mark.parametrize("name", ["FormCol", "FormLine"])
def test_the_documented_png_is_committed_and_is_a_png(name: str) -> None:
    png = ROOT / "docs" / f"{name}.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rendering_never_mutates_the_library() -> None:
    lib = trained_column()
    before = copy.deepcopy(lib)
    render_behavior(typed(lib), "GotoHead")
    render_hierarchy(typed(lib))
    render_tree(typed(lib))
    assert lib == before


def test_a_hierarchy_deeper_than_the_stack_renders(tmp_path: Path) -> None:
    from test_compile import chain_spec

    spec = chain_spec(tmp_path / "chain.hitab", 1500)
    lib = compile_program(load_valid([str(spec)]).program, ["B0"])
    lines = render_tree(typed(lib)).splitlines()
    assert len(lines) == 1 + 2 * 1500  # B0, then under each level its call and Done
    assert lines[1500].endswith("├── Stop") and lines[-1] == "└── Done"
    assert render_hierarchy(typed(lib)).count(" -> ") == 1499
