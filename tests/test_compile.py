"""The compile phase on the paper's column formation: every binding of the hierarchy, the
instances the runtime directs agents to, group features with their per-group inner features,
the targets the runtime must resolve; and `hitabc compile` (summary, diagnostics with carets,
byte-identical output, atomic replacement)."""

from __future__ import annotations

import json
import re
import shutil
from functools import cache
from pathlib import Path
from typing import Any

import pytest
from conftest import CORPUS, ROOT, run_cli

from hitabc.compiler import compile_program
from hitabc.core.errors import CompileError, SpecError
from hitabc.core.vocabulary import LIBRARY_FORMAT, LIBRARY_SCHEMA_VERSION
from hitabc.model.check import load_valid

FORMATIONS = ROOT / "specs" / "formations"
COLUMN = FORMATIONS / "column.hitab"
LINE_BASE = CORPUS / "conflicts" / "_line.hitab"


@cache
def _column_text() -> str:
    return json.dumps(compile_program(load_valid([str(COLUMN)]).program))


@pytest.fixture
def lib() -> dict[str, Any]:
    return json.loads(_column_text())


def by_name(lib: dict[str, Any], name: str) -> dict[str, Any]:
    found = [i for i in lib["instances"] if i["name"] == name]
    assert len(found) == 1, f"{name}: {[i['name'] for i in lib['instances']]}"
    return found[0]


def state(inst: dict[str, Any], label: str) -> dict[str, Any]:
    return next(s for s in inst["states"] if s["name"] == label)


def names(lib: dict[str, Any], members: list[Any]) -> list[str | None]:
    return [lib["instances"][m]["name"] if isinstance(m, int) else m for m in members]


def feature(inst: dict[str, Any], label: str) -> dict[str, Any]:
    return next(f for f in inst["features"] if f["label"] == label)


# ---- the instance graph of the column ----------------------------------------------------
def test_the_column_entry_runs_formcol_bound_to_the_goal(lib: dict[str, Any]) -> None:
    assert (lib["format"], lib["schema_version"], lib["kind"]) == (
        LIBRARY_FORMAT,
        LIBRARY_SCHEMA_VERSION,
        "compiled",
    )
    top = lib["instances"][lib["entries"]["Column"]]
    assert top["name"] == "FormCol(A=Goal)"
    assert (top["behavior"], top["owner"], top["owner_kind"]) == ("FormCol", "Line", "controller")
    assert top["bindings"] == {"A": "Goal"}
    assert lib["entries"]["FormCol"] == top["id"]  # compiled once: runnable by its name too
    assert [s["name"] for s in top["states"]] == [
        "Start",
        "AlignTailCol",
        "FaceAway",
        "FormLine",
        "Done",
    ]
    line = by_name(lib, "FormLine(A=Goal)")
    assert [s["name"] for s in line["states"]] == [
        "Start",
        "MoveMids",
        "SpreadMids",
        "AlignTail",
        "AlignTailNeg",
        "FinishLine",
        "FaceGoal",
        "AlignLikeHead",
        "Done",
    ]


def test_formcol_binds_aligntailcol_and_the_joints_to_targets(lib: dict[str, Any]) -> None:
    top = by_name(lib, "FormCol(A=Goal)")
    align = state(top, "AlignTailCol")
    assert align["kind"] == "behavior"
    assert lib["instances"][align["instance"]]["name"] == "AlignTailCol(A=Goal)"
    away = state(top, "FaceAway")
    assert (away["kind"], away["joint"], away["bindings"]) == ("joint", "FaceAway", {"X": "T"})
    # The Head turns its back to the Tail, which stops; the Mids are left as they are.
    assert names(lib, away["members"]) == ["FaceAwayFrom(X=T)", "done", None]
    assert lib["instances"][state(top, "FormLine")["instance"]]["name"] == "FormLine(A=Goal)"
    line = by_name(lib, "FormLine(A=Goal)")
    move = state(line, "MoveMids")
    assert (move["kind"], move["joint"], move["bindings"]) == (
        "joint",
        "MoveMids",
        {"X": "T", "Y": "H"},
    )
    # The Head stops, done; the Tail runs CreateSpace = MoveAwaySome(CM, H); the Mids run
    # MoveBetweenAvoid bound to the joint's (T, H).
    assert names(lib, move["members"]) == [
        "done",
        "MoveAwaySome(X=CM, Y=H)",
        "MoveBetweenAvoid(X=T, Y=H)",
    ]
    spread = state(line, "SpreadMids")
    assert names(lib, spread["members"]) == [
        None,
        "KeepDistance(X=CM, Y=H)",
        "SpreadBetween(X=T, Y=H)",
    ]
    face = state(line, "FaceGoal")
    assert face["bindings"] == {"X": "Goal"}
    assert names(lib, face["members"]) == ["AlignFront(X=Goal)", None, None]
    assert state(top, "Done") == {"name": "Done", "kind": "done"}


def test_initht_sends_the_head_to_face_the_goal_and_the_tail_to_the_head(
    lib: dict[str, Any],
) -> None:
    align = by_name(lib, "AlignTailCol(A=Goal)")
    init = state(align, "InitHT")
    assert init["bindings"] == {"X": "Goal"}
    head, tail, mid = init["members"]
    assert lib["instances"][head]["name"] == "AlignFront(X=Goal)"
    # The Tail member is the alias GotoHead: GotoAvoid with X bound to H, whatever InitHT's X.
    assert lib["instances"][tail]["name"] == "GotoAvoid(X=H)"
    assert lib["entries"]["GotoHead"] == tail
    assert mid is None  # continuation
    # The Tail circles one way only, counter-clockwise (CircleNegAvoid), round the Head.
    assert [st["name"] for st in align["states"]] == ["Start", "InitHT", "AlignTailNeg", "Done"]
    assert names(lib, state(align, "AlignTailNeg")["members"]) == [
        None,
        "CircleNegAvoid(X=H)",
        None,
    ]
    assert state(lib["instances"][head], "TurnToward")["targets"] == ["Goal"]
    assert state(lib["instances"][tail], "MoveToward")["targets"] == ["H"]


def test_one_instance_per_binding_shared_wherever_it_is_used(lib: dict[str, Any]) -> None:
    keys = [
        (i["behavior"], tuple(sorted(i["bindings"].items())))
        for i in lib["instances"]
        if i["behavior"]
    ]
    assert len(keys) == len(set(keys))
    finish = by_name(lib, "FormLine(A=Goal)")
    _, tail, mid = state(finish, "AlignLikeHead")["members"]
    assert tail == mid and lib["instances"][tail]["name"] == "AlignLike(X=H)"
    assert [i["id"] for i in lib["instances"]] == list(range(len(lib["instances"])))


def test_group_features_carry_the_inner_feature_of_each_group(lib: dict[str, Any]) -> None:
    top = by_name(lib, "FormCol(A=Goal)")
    mids_between = feature(by_name(lib, "FormLine(A=Goal)"), "MidsBetween(T, H)")
    assert mids_between == {
        "label": "MidsBetween(T, H)",
        "kind": "group",
        "group_feature": "MidsBetween",
        "aggregator": "Max",
        "groups": [2],
        "per_group": {
            "2": {"kind": "primitive", "primitive": "DistanceBetween", "targets": ["T", "H"]}
        },
    }
    assert feature(top, "Done") == {"label": "Done", "kind": "done"}
    assert feature(top, "Finished") == {"label": "Finished", "kind": "finished"}
    aligned = feature(by_name(lib, "AlignTailCol(A=Goal)"), "TailAligned(Me, A, T)")
    assert (aligned["aggregator"], aligned["groups"]) == ("Average", [0])
    assert aligned["per_group"]["0"]["targets"] == ["Me", "Goal", "T"]  # A bound to Goal
    done = feature(by_name(lib, "FormLine(A=Goal)"), "MidsDone")
    assert (done["aggregator"], done["groups"]) == ("Min", [0, 1, 2])
    assert done["per_group"] == {str(g): {"kind": "done"} for g in (0, 1, 2)}


def test_the_library_lists_the_targets_the_runtime_must_resolve(lib: dict[str, Any]) -> None:
    assert lib["targets_used"] == ["CF", "CM", "Goal", "H", "Me", "SCF", "T"]
    assert lib["target_kinds"] == [
        "closest(group 0)",
        "closest(group 1)",
        "closest(group 2)",
        "closest(parent)",
        'marker "HomeBase"',
        "second_closest(parent)",
        "self",
    ]
    assert lib["targets"]["H"] == {"kind": "closest", "scope": "group", "rank": 1, "group": 0}
    assert lib["targets"]["SCF"] == {"kind": "closest", "scope": "parent", "rank": 2}
    assert lib["targets"]["Goal"] == {"kind": "marker", "name": "HomeBase"}
    assert "Assoc" in lib["targets"] and "Assoc" not in lib["targets_used"]


def test_declarations_the_runtime_and_trainer_read_are_all_there(lib: dict[str, Any]) -> None:
    assert lib["controllers"]["Line"]["groups"] == [
        {"index": 0, "name": "Head", "type": "Robot", "type_kind": "agent"},
        {"index": 1, "name": "Tail", "type": "Robot", "type_kind": "agent"},
        {"index": 2, "name": "Mid", "type": "Robot", "type_kind": "agent"},
    ]
    assert lib["aliases"]["CreateSpace"] == {
        "base": "MoveAwaySome",
        "params": [],
        "bindings": {"X": "CM", "Y": "H"},
    }
    assert lib["joints"]["MoveMids"]["members"] == ["Done", "CreateSpace", "MoveBetweenAvoid(X, Y)"]
    form = lib["behaviors"]["FormCol"]
    assert form["feature_types"] == ["flag", "flag", "flag"]
    # The reads lines of column.hitab, state by state.
    assert form["reads"] == {
        "Start": ["Finished"],
        "AlignTailCol": ["Done"],
        "FormLine": ["Done"],
        "FaceAway": ["HeadDone"],
    }
    line = lib["behaviors"]["FormLine"]
    assert line["feature_types"] == ["flag", "flag", "flag", "number", "angle"]
    assert line["reads"]["SpreadMids"] == ["MidsBetween(T, H)", "TailBehind(T)"]
    assert line["reads"]["AlignTail"] == line["reads"]["AlignTailNeg"] == ["TailBehind(T)"]
    assert "Start" not in line["reads"]  # Start has one way out
    assert "reads" not in lib["behaviors"]["GotoAvoid"]
    assert form["transitions"]["Start"] == {"source": "learn"}
    assert "Done" not in form["transitions"]  # Done returns to Start at once
    used = {i["behavior"] for i in lib["instances"] if i["behavior"]}
    assert used <= set(lib["behaviors"])


def test_every_instance_reference_resolves(lib: dict[str, Any]) -> None:
    n = len(lib["instances"])
    for inst in lib["instances"]:
        for s in inst["states"]:
            refs = (
                [s["instance"]]
                if s["kind"] == "behavior"
                else [m for m in s.get("members", []) if isinstance(m, int)]
            )
            assert all(0 <= r < n for r in refs)


def test_specialisation_gives_one_instance_per_distinct_binding(tmp_path: Path) -> None:
    shutil.copy(LINE_BASE, tmp_path / "_line.hitab")
    (tmp_path / "two.hitab").write_text(
        'hitab 1\nuse "_line.hitab"\n'
        "joint Face(X) on Line = (AlignFront(X), AlignFront(X), _)\n"
        "behavior Twice for Line {\n"
        "    states   Face(Goal), Face(H), Done\n"
        "    features MidsDone\n}\n",
        encoding="utf-8",
    )
    with pytest.raises(SpecError, match="E027"):
        load_valid([str(tmp_path / "two.hitab")])  # the same state twice needs labels
    (tmp_path / "two.hitab").write_text(
        'hitab 1\nuse "_line.hitab"\n'
        "joint Face(X) on Line = (AlignFront(X), AlignFront(X), _)\n"
        "behavior Twice for Line {\n"
        "    states   ToGoal = Face(Goal), ToHead = Face(H), Done\n"
        "    features MidsDone\n}\n",
        encoding="utf-8",
    )
    lib = compile_program(load_valid([str(tmp_path / "two.hitab")]).program)
    fronts = sorted(i["name"] for i in lib["instances"] if i["behavior"] == "AlignFront")
    assert fronts == ["AlignFront(X=Goal)", "AlignFront(X=H)"]
    assert "AlignFront" not in lib["entries"]  # two bindings: no single instance to run


def test_compiling_twice_gives_the_same_library() -> None:
    program = load_valid([str(FORMATIONS / "formations.hitab")]).program
    assert json.dumps(compile_program(program)) == json.dumps(compile_program(program))


def test_an_unknown_entry_is_e043() -> None:
    with pytest.raises(CompileError) as info:
        compile_program(load_valid([str(COLUMN)]).program, ["Colum"])
    assert [d.code for d in info.value.diagnostics] == ["E043"]


# ---- hitabc compile --------------------------------------------------------------------
def test_compile_writes_the_library_and_a_one_line_summary(tmp_path: Path) -> None:
    out = tmp_path / "column.json"
    result = run_cli("compile", str(COLUMN), "-o", str(out))
    assert result.exit_code == 0, result.stderr
    lines = result.stdout.splitlines()
    assert len(lines) == 1
    assert lines[0] == (
        f"{out}: 16 behaviors, 14 instances; targets used: CF, CM, Goal, H, Me, SCF, T"
    )
    assert json.loads(out.read_text(encoding="utf-8"))["entries"]["Column"] == 1


def test_compiling_the_same_spec_twice_is_byte_identical(tmp_path: Path) -> None:
    spec = FORMATIONS / "formations.hitab"
    assert run_cli("compile", str(spec), "-o", str(tmp_path / "a.json")).exit_code == 0
    assert run_cli("compile", str(spec), "-o", str(tmp_path / "b.json")).exit_code == 0
    assert (tmp_path / "a.json").read_bytes() == (tmp_path / "b.json").read_bytes()


def test_compile_with_entries_compiles_only_what_they_reach(tmp_path: Path) -> None:
    out = tmp_path / "lib.json"
    result = run_cli(
        "compile", str(COLUMN), "-o", str(out), "--entry", "GotoHead", "--entry", "CreateSpace"
    )
    assert result.exit_code == 0, result.stderr
    lib = json.loads(out.read_text(encoding="utf-8"))
    assert [i["name"] for i in lib["instances"]] == ["GotoAvoid(X=H)", "MoveAwaySome(X=CM, Y=H)"]
    assert lib["targets_used"] == ["CM", "H"]


def test_compile_errors_print_with_the_spec_line_and_keep_the_old_output(tmp_path: Path) -> None:
    out = tmp_path / "lib.json"
    out.write_text("previous", encoding="utf-8")
    spec = CORPUS / "conflicts" / "movemids.hitab"
    result = run_cli("compile", str(spec), "-o", str(out))
    assert result.exit_code == 1
    assert "error[E042]" in result.stderr
    assert "  13 |     states   MoveMids(T, H), Done" in result.stderr
    assert "^~~~~~~~~~~~~~" in result.stderr
    assert out.read_text(encoding="utf-8") == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lib.json"]


def test_spec_errors_print_with_carets_too(tmp_path: Path) -> None:
    spec = CORPUS / "conflicts" / "binding_not_a_target.hitab"
    result = run_cli("compile", str(spec), "-o", str(tmp_path / "lib.json"))
    assert result.exit_code == 1
    assert "error[E041]: 'AlignLike' is a behavior, not a target or parameter" in result.stderr
    assert "states   InitHT(AlignLike), Done" in result.stderr
    assert not (tmp_path / "lib.json").exists()


def test_compile_reports_an_entry_with_unbound_parameters(tmp_path: Path) -> None:
    result = run_cli("compile", str(COLUMN), "-o", str(tmp_path / "x.json"), "--entry", "FormCol")
    assert result.exit_code == 1
    assert "error[E040]: parameter(s) A of 'FormCol' are unbound at the top" in result.stderr
    assert "behavior MyFormCol = FormCol(A: Goal)" in result.stderr


def test_compile_usage_errors_exit_2(tmp_path: Path) -> None:
    assert run_cli("compile", str(COLUMN)).exit_code == 2  # no -o
    assert run_cli("compile", "-o", str(tmp_path / "x.json")).exit_code == 2  # no spec


def test_compile_into_a_missing_directory_is_a_clear_error(tmp_path: Path) -> None:
    result = run_cli("compile", str(COLUMN), "-o", str(tmp_path / "no" / "lib.json"))
    assert result.exit_code == 1
    assert "cannot write" in result.stderr


def chain_spec(path: Path, depth: int) -> Path:
    """B0 runs B1 runs ... runs an atomic: a hierarchy deeper than Python's stack."""
    lines = ["hitab 1", "agent R {", "    atomic  Stop", "    feature Obstacle", "}"]
    for i in range(depth):
        below = f"B{i + 1}" if i < depth - 1 else "Stop"
        lines += [
            f"behavior B{i} for R {{",
            f"    states   {below}, Done",
            "    features Obstacle",
            "}",
        ]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_a_hierarchy_deeper_than_the_stack_compiles(tmp_path: Path) -> None:
    spec = chain_spec(tmp_path / "chain.hitab", 1500)
    lib = compile_program(load_valid([str(spec)]).program, ["B0"])
    assert len(lib["instances"]) == 1500
    first = lib["instances"][lib["entries"]["B0"]]
    assert lib["instances"][state(first, "B1")["instance"]]["name"] == "B1"


def test_the_compile_benchmark_runs_on_a_small_spec(capsys: pytest.CaptureFixture[str]) -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "compile_bench", ROOT / "benchmarks" / "compile_bench.py"
    )
    assert spec and spec.loader
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    assert bench.main(["--lines", "300", "--repeat", "1", "--no-earley"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert re.fullmatch(r"compile_10k_lines_s=\d+\.\d{3}", last)
