"""Training a library from demonstrations, reading it back with explain, and the `train` and
`explain` commands: held-out switches are reproduced, training is byte-identical for a seed,
and no failure replaces a previous output."""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from conftest import CORPUS, ROOT, run_cli, typed

from hitabc.cli import spec_commands as cli_module
from hitabc.compiler.pipeline import library_from
from hitabc.core.errors import DemoError, UsageError
from hitabc.learning.explain import explain, input_text, transition_edges
from hitabc.learning.samples import Sample, SampleKind, write_demo_csv
from hitabc.learning.train import train_library, untrained_states
from hitabc.library import dumps, load_library, parse_library, save_library
from hitabc.library.model import Input, Slot
from hitabc.runtime.learned import predictor_from_slot

COLUMN = ROOT / "specs" / "formations" / "column.hitab"
AUTHORED = CORPUS / "demos" / "authored.hitab"
SWITCH, CONTINUE = SampleKind.SWITCH, SampleKind.CONTINUATION


@pytest.fixture(scope="module")
def library() -> dict[str, Any]:
    return library_from(str(COLUMN)).to_json()


# -- scripted demonstrators -----------------------------------------------------------------
Demonstrator = Callable[[np.random.Generator, int], list[Sample]]


def goto_episode(rng: np.random.Generator, episode: int) -> list[Sample]:
    """MoveToward until DistanceTo(X) < 1, then Done; some episodes start already there."""
    d = float(rng.uniform(0.2, 1.0) if rng.random() < 0.2 else rng.uniform(3.0, 15.0))
    if d < 1:
        return [Sample("GotoAvoid", episode, 0, "0", "Start", "Done", SWITCH, (d,))]
    out = [
        Sample("GotoAvoid", episode, 0, "0", "Start", "MoveToward", SWITCH, (d,)),
        Sample("GotoAvoid", episode, 0, "0", "MoveToward", "MoveToward", CONTINUE, (d,)),
    ]
    step = 0
    while d >= 1:
        step += 1
        d -= float(rng.uniform(0.1, 0.5))
        nxt, kind = ("Done", SWITCH) if d < 1 else ("MoveToward", CONTINUE)
        out.append(Sample("GotoAvoid", episode, step, "0", "MoveToward", nxt, kind, (d,)))
    return out


def align_episode(rng: np.random.Generator, episode: int) -> list[Sample]:
    """TurnToward until |AngleTo(X)| < 5, then Done; the start may be anywhere on the circle."""
    a = float(rng.uniform(-180.0, 180.0))
    if rng.random() < 0.15:
        a = float(rng.uniform(-4.9, 4.9))
    if abs(a) < 5:
        return [Sample("AlignFront", episode, 0, "1", "Start", "Done", SWITCH, (a,))]
    out = [
        Sample("AlignFront", episode, 0, "1", "Start", "TurnToward", SWITCH, (a,)),
        Sample("AlignFront", episode, 0, "1", "TurnToward", "TurnToward", CONTINUE, (a,)),
    ]
    step = 0
    while abs(a) >= 5:
        step += 1
        a -= float(np.sign(a) * min(abs(a), rng.uniform(3.0, 12.0)))
        nxt, kind = ("Done", SWITCH) if abs(a) < 5 else ("TurnToward", CONTINUE)
        out.append(Sample("AlignFront", episode, step, "1", "TurnToward", nxt, kind, (a,)))
    return out


def episodes(demonstrator: Demonstrator, seed: int, n: int) -> list[list[Sample]]:
    rng = np.random.default_rng(seed)
    return [demonstrator(rng, e) for e in range(n)]


def write_demos(directory: Path, library: dict[str, Any], seed: int = 0, n: int = 40) -> None:
    directory.mkdir(parents=True, exist_ok=True)
    for name, demonstrator in (("GotoAvoid", goto_episode), ("AlignFront", align_episode)):
        rows = [s for ep in episodes(demonstrator, seed, n) for s in ep]
        write_demo_csv(directory / f"{name}.csv", typed(library), name, rows)


@pytest.fixture
def demos(tmp_path: Path, library: dict[str, Any]) -> Path:
    write_demos(tmp_path / "demos", library)
    return tmp_path / "demos"


def accuracy(trained: dict[str, Any], held_out: list[Sample]) -> float:
    b = trained["behaviors"][held_out[0].behavior]
    hits = 0
    for state in {s.state for s in held_out}:
        rows = [s for s in held_out if s.state == state]
        slot = b["transitions"][state]
        got = predictor_from_slot(Slot.from_json(slot))(np.array([s.values for s in rows]))
        hits += sum(slot["classes"][g] == s.next_state for g, s in zip(got, rows, strict=True))
    return hits / len(held_out)


# -- training -------------------------------------------------------------------------------
@pytest.mark.parametrize("learner", ["tree", "knn"])
@pytest.mark.parametrize("demonstrator", [goto_episode, align_episode])
def test_held_out_switches_are_reproduced(
    tmp_path: Path, library: dict[str, Any], demonstrator: Demonstrator, learner: str
) -> None:
    runs = episodes(demonstrator, 11, 80)
    train, held = runs[:60], [s for ep in runs[60:] for s in ep]
    name = held[0].behavior
    write_demo_csv(tmp_path / f"{name}.csv", typed(library), name, [s for ep in train for s in ep])
    trained = train_library(typed(library), [tmp_path], learner).to_json()
    assert accuracy(trained, held) >= 0.95
    switches = [s for s in held if s.kind is SWITCH and s.state != s.next_state]
    assert accuracy(trained, switches) >= 0.95


def test_training_is_byte_identical_for_a_seed(library: dict[str, Any], demos: Path) -> None:
    first = dumps(train_library(typed(library), [demos], seed=3).to_json())
    assert first == dumps(train_library(typed(library), [demos], seed=3).to_json())
    parse_library(first)  # the library loader accepts what training writes


def test_trained_library_records_its_training(library: dict[str, Any], demos: Path) -> None:
    trained = train_library(
        typed(library), [demos], max_depth=4, min_samples_leaf=2, seed=5
    ).to_json()
    assert trained["kind"] == "trained" and library["kind"] == "compiled"
    record = trained["training"]
    assert record["learner"] == "tree" and record["seed"] == 5
    assert record["options"] == {"criterion": "entropy", "max_depth": 4, "min_samples_leaf": 2}
    assert record["sources"] == [str(demos / "AlignFront.csv"), str(demos / "GotoAvoid.csv")]
    assert set(record["samples"]) == {"AlignFront", "GotoAvoid"}
    slot = trained["behaviors"]["GotoAvoid"]["transitions"]["MoveToward"]
    assert slot["source"] == "trained" and slot["learner"] == "tree"
    assert slot["samples"] == record["samples"]["GotoAvoid"]["MoveToward"]
    assert trained["behaviors"]["AlignLike"]["transitions"]["Start"] == {"source": "learn"}
    assert "GotoAvoid" not in untrained_states(typed(trained)) and "AlignLike" in untrained_states(
        typed(trained)
    )
    for key in ("instances", "entries", "targets", "joints", "group_features"):
        assert trained[key] == library[key]


def test_retraining_starts_over(tmp_path: Path, library: dict[str, Any], demos: Path) -> None:
    other = tmp_path / "other"
    other.mkdir()
    rows = [s for ep in episodes(goto_episode, 99, 10) for s in ep]
    write_demo_csv(other / "GotoAvoid.csv", typed(library), "GotoAvoid", rows)
    once = train_library(typed(library), [demos]).to_json()
    again = train_library(typed(once), [other], learner="knn", k=3).to_json()
    assert dumps(again) == dumps(
        train_library(typed(library), [other], learner="knn", k=3).to_json()
    )
    assert again["behaviors"]["AlignFront"]["transitions"]["TurnToward"] == {"source": "learn"}


def test_authored_transitions_are_replaced_then_restored(tmp_path: Path) -> None:
    library = library_from(str(AUTHORED)).to_json()
    authored = library["behaviors"]["Approach"]["transitions"]["MoveToward"]
    rows = [
        Sample(
            "Approach",
            0,
            i,
            "0",
            "MoveToward",
            "Stop" if d < 2 else "MoveToward",
            SWITCH if d < 2 else CONTINUE,
            (d, 0.0),
        )
        for i, d in enumerate([5, 4, 3, 1.5])
    ]
    write_demo_csv(tmp_path / "Approach.csv", typed(library), "Approach", rows)
    trained = train_library(typed(library), [tmp_path]).to_json()
    slots = trained["behaviors"]["Approach"]["transitions"]
    assert slots["MoveToward"]["source"] == "trained"
    assert slots["MoveToward"]["replaces"] == authored
    assert slots["Stop"]["source"] == "authored"  # no samples: the spec's rules stay
    (tmp_path / "Approach.csv").unlink()
    wander = [Sample("Wander", 0, 0, "0", "Start", "Stop", SWITCH, (1.0,))]
    write_demo_csv(tmp_path / "Wander.csv", typed(library), "Wander", wander)
    retrained = train_library(typed(trained), [tmp_path]).to_json()
    assert retrained["behaviors"]["Approach"] == library["behaviors"]["Approach"]


def test_progress_is_reported_for_every_slot(library: dict[str, Any], demos: Path) -> None:
    calls: list[tuple[int, int, str]] = []
    train_library(typed(library), [demos], progress=lambda *a: calls.append(a)).to_json()
    assert calls == [
        (1, 4, "AlignFront.Start"),
        (2, 4, "AlignFront.TurnToward"),
        (3, 4, "GotoAvoid.Start"),
        (4, 4, "GotoAvoid.MoveToward"),
    ]


def test_bad_options_and_bad_demos_are_refused(library: dict[str, Any], demos: Path) -> None:
    with pytest.raises(UsageError):
        train_library(typed(library), [demos], learner="svm").to_json()
    with pytest.raises(UsageError):
        train_library(typed(library), [demos], max_depth=0).to_json()
    with pytest.raises(DemoError):
        train_library(typed(library), [CORPUS / "demos" / "bad" / "ragged.csv"]).to_json()


# -- explain --------------------------------------------------------------------------------
def test_explain_reads_trees_constants_and_untrained_states(
    library: dict[str, Any], demos: Path
) -> None:
    trained = train_library(typed(library), [demos]).to_json()
    text = explain(typed(trained), "GotoAvoid")
    assert text.startswith(
        "behavior GotoAvoid\n  features: DistanceTo(X) (number)\n  trained by tree (seed 0) from "
    )
    assert "  state MoveToward: decision tree from" in text
    assert "    if DistanceTo(X) <= " in text and "    else:\n      -> MoveToward" in text
    assert "Done" not in text.split("state")[0]
    align = explain(typed(trained), "AlignFront")
    # a tree reads an angle signed and as a turn, printed as arcs of signed angles
    assert "AngleTo(X) >= 0 or AngleTo(X) <= " in align and "cos(" not in align
    assert "state Orbit: not trained (no samples); stays in Orbit" in explain(
        typed(trained), "CircleAvoid"
    )
    with pytest.raises(UsageError, match="did you mean 'GotoAvoid'"):
        explain(typed(trained), "GotoAvod")


def test_explain_names_what_a_state_reads(library: dict[str, Any], demos: Path) -> None:
    """A state with a `reads` line says which features its transition may read."""
    lib = copy.deepcopy(library)
    lib["behaviors"]["GotoAvoid"]["reads"] = {"MoveToward": ["DistanceTo(X)"]}
    text = explain(train_library(typed(lib), [demos]), "GotoAvoid")
    assert "  state MoveToward: decision tree from" in text
    line = next(x for x in text.splitlines() if x.startswith("  state MoveToward:"))
    assert line.endswith("  [reads DistanceTo(X)]")
    assert "[reads" not in next(x for x in text.splitlines() if x.startswith("  state Start:"))


def test_explain_constants_knn_and_authored(tmp_path: Path) -> None:
    library = library_from(str(AUTHORED)).to_json()
    rows = [Sample("Wander", 0, i, "0", "Start", "Stop", SWITCH, (float(i),)) for i in range(3)]
    rows += [
        Sample("Wander", 0, i, "0", "Stop", nxt, SWITCH, (float(i),))
        for i, nxt in enumerate(["Stop", "MoveToward", "MoveToward"])
    ]
    write_demo_csv(tmp_path / "Wander.csv", typed(library), "Wander", rows)
    trained = train_library(typed(library), [tmp_path], learner="knn", k=2).to_json()
    text = explain(typed(trained), "Wander")
    assert "state Start: always -> Stop  (constant, 3 samples)" in text
    assert "state Stop: k-nearest neighbours" in text and "Stop 1, MoveToward 2" in text
    approach = explain(typed(trained), "Approach")
    assert "  if DistanceTo(X) < 2 -> Stop" in approach and "  if always -> MoveToward" in approach


def test_transition_edges(library: dict[str, Any], demos: Path) -> None:
    b = train_library(typed(library), [demos]).behaviors["GotoAvoid"]
    edges = transition_edges(b.transitions["MoveToward"], b.features, b.feature_types)
    assert [t for t, _ in edges] == ["MoveToward", "Done"]
    assert edges[0][1].startswith("DistanceTo(X) > ") and edges[1][1].startswith(
        "DistanceTo(X) <= "
    )
    assert transition_edges(b.transitions["Start"], b.features)[0][1] != ""
    assert transition_edges(Slot("learn"), b.features) == []
    leaving = transition_edges(b.transitions["MoveToward"], b.features, state="MoveToward")
    assert leaving == edges[1:]
    slot = {
        "source": "authored",
        "rules": [
            {
                "to": "Done",
                "when": {
                    "op": "and",
                    "args": [
                        {"op": "<", "args": [{"feature": 0}, {"const": 1}]},
                        {"op": "not", "args": [{"feature": 1}]},
                    ],
                },
            }
        ],
    }
    assert transition_edges(Slot.from_json(slot), ["D", "F"]) == [("Done", "D < 1 and not F")]


def test_tree_paths_merge_bounds() -> None:
    slot = {
        "source": "trained",
        "learner": "tree",
        "classes": ["A", "B"],
        "samples": 3,
        "inputs": [{"feature": 0, "transform": "identity"}],
        "children_left": [1, 3, -1, -1, -1],
        "children_right": [2, 4, -1, -1, -1],
        "feature": [0, 0, -1, -1, -1],
        "threshold": [5.0, 2.0, 0.0, 0.0, 0.0],
        "node_class": [0, 0, 0, 1, 0],
        "node_samples": [3, 2, 1, 1, 1],
    }
    assert transition_edges(Slot.from_json(slot), ["D"]) == [
        ("A", "(2 < D <= 5) or (D > 5)"),
        ("B", "D <= 2"),
    ]


@pytest.mark.parametrize(
    "transform,lo,hi,text",
    [
        ("cos", None, float(np.cos(np.radians(11.5))), "|A| >= 11.5"),
        ("cos", float(np.cos(np.radians(170))), None, "|A| < 170"),
        ("cos", -0.5, 0.5, "60 <= |A| < 120"),
        ("sin", None, 0.5, "(A <= 30 or A >= 150)"),
        ("sin", None, -0.5, "-150 <= A <= -30"),
        ("sin", 0.5, None, "30 < A < 150"),
        ("sin", -0.5, None, "(A > -30 or A < -150)"),
        ("sin", -0.5, 0.5, "-0.5 < sin(A) <= 0.5"),
        ("turn", None, 90.0, "0 <= A <= 90"),
        ("turn", None, 200.0, "(A >= 0 or A <= -160)"),
        ("turn", 100.0, None, "(A > 100 or A < 0)"),
        ("turn", 200.0, None, "-160 < A < 0"),
        ("turn", 100.0, 200.0, "(A > 100 or A <= -160)"),
        ("turn", 200.0, 300.0, "-160 < A <= -60"),
    ],
)
def test_angle_splits_read_as_angles(
    transform: str, lo: float | None, hi: float | None, text: str
) -> None:
    assert input_text(Input(0, transform), ["A"], ["angle"], lo, hi) == text


@pytest.mark.parametrize(
    "transform,t",
    [("cos", 0.3), ("cos", -0.8), ("sin", 0.4), ("sin", -0.7), ("turn", 75.0), ("turn", 250.0)],
)
def test_angle_texts_are_exact(transform: str, t: float) -> None:
    """The printed arc holds exactly the angles whose cos/sin/turn is <= t (away from the
    edge)."""
    a = np.linspace(-179.9, 180, 4000)
    if transform == "turn":
        value = np.mod(a, 360.0)
    else:
        value = np.cos(np.radians(a)) if transform == "cos" else np.sin(np.radians(a))
    text = input_text(Input(0, transform), ["a"], None, None, t)
    holds = _holds(text.replace("|a|", "abs(a)"), a)
    near_edge = np.abs(value - t) < 1e-3  # the printed degrees are rounded
    np.testing.assert_array_equal(holds[~near_edge], (value <= t)[~near_edge])


def _holds(expr: str, a: np.ndarray) -> np.ndarray:
    """Evaluate 'x <= a <= y', '(... or ...)' and 'abs(a) >= x' element-wise."""
    expr = expr.strip("()")
    if " or " in expr:
        left, right = expr.split(" or ")
        return _holds(left, a) | _holds(right, a)
    parts = expr.split()
    values = {"a": a, "abs(a)": np.abs(a)}
    ops = {"<": np.less, "<=": np.less_equal, ">": np.greater, ">=": np.greater_equal}
    out = np.ones_like(a, dtype=bool)
    for i in range(0, len(parts) - 2, 2):
        x, op, y = parts[i], parts[i + 1], parts[i + 2]
        out &= ops[op](
            values[x] if x in values else float(x), values[y] if y in values else float(y)
        )
    return out


def test_flags_read_as_flags() -> None:
    spec = Input(0, "identity")
    assert input_text(spec, ["Done"], ["flag"], None, 0.5) == "not Done"
    assert input_text(spec, ["Done"], ["flag"], 0.5, None) == "Done"
    assert input_text(spec, ["N"], ["number"], 0.5, None) == "N > 0.5"


# -- the commands ---------------------------------------------------------------------------
def test_train_command_from_a_spec(tmp_path: Path, demos: Path) -> None:
    out = tmp_path / "trained.json"
    result = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(out))
    assert result.exit_code == 0, result.stderr
    assert "GotoAvoid: " in result.stdout and "AlignFront: " in result.stdout
    assert "warning: no samples for 14 behavior(s)" in result.stderr
    assert load_library(out)["kind"] == "trained"
    result = run_cli("explain", str(out), "--behavior", "GotoAvoid")
    assert result.exit_code == 0 and "if DistanceTo(X) <= " in result.stdout


def test_train_command_from_a_library_is_deterministic(
    tmp_path: Path, library: dict[str, Any], demos: Path
) -> None:
    lib = tmp_path / "column.json"
    save_library(library, lib)
    outs = [tmp_path / "a.json", tmp_path / "b.json"]
    for out in outs:
        result = run_cli(
            "train",
            str(lib),
            "--demos",
            str(demos),
            "-o",
            str(out),
            "--learner",
            "tree",
            "--max-depth",
            "3",
            "--seed",
            "7",
        )
        assert result.exit_code == 0, result.stderr
    assert outs[0].read_bytes() == outs[1].read_bytes()
    assert json.loads(outs[0].read_text())["training"]["options"]["max_depth"] == 3
    knn = run_cli(
        "train", str(lib), "--demos", str(demos), "-o", str(outs[0]), "--learner", "knn", "--k", "3"
    )
    assert knn.exit_code == 0 and json.loads(outs[0].read_text())["training"]["options"] == {"k": 3}


def previous(tmp_path: Path) -> Path:
    out = tmp_path / "trained.json"
    out.write_text("previous\n")
    return out


def test_train_command_missing_and_empty_demos(tmp_path: Path) -> None:
    out = previous(tmp_path)
    result = run_cli("train", str(COLUMN), "--demos", str(tmp_path / "nowhere"), "-o", str(out))
    assert result.exit_code == 1 and "error[E006]" in result.stderr
    (tmp_path / "empty").mkdir()
    result = run_cli("train", str(COLUMN), "--demos", str(tmp_path / "empty"), "-o", str(out))
    assert result.exit_code == 1 and "error[E060]" in result.stderr
    assert out.read_text() == "previous\n"


def test_train_command_reports_every_bad_row(tmp_path: Path) -> None:
    out = previous(tmp_path)
    bad = CORPUS / "demos" / "bad"
    result = run_cli(
        "train",
        str(COLUMN),
        "--demos",
        str(bad / "bad_numbers.csv"),
        "--demos",
        str(bad / "unknown_state.csv"),
        "-o",
        str(out),
    )
    assert result.exit_code == 1
    assert result.stderr.count("error[E066]") == 8 and result.stderr.count("error[E064]") == 4
    assert "bad_numbers.csv:2:8: error[E066]" in result.stderr
    assert "12 error(s)" in result.stderr
    assert out.read_text() == "previous\n"


def test_train_command_unwritable_output_keeps_the_previous(
    tmp_path: Path, demos: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = previous(tmp_path)

    def disk_full(src: str, dst: str) -> None:
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", disk_full)
    result = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(out))
    assert result.exit_code == 1 and "No space left on device" in result.stderr
    assert out.read_text() == "previous\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["demos", "trained.json"]
    monkeypatch.undo()
    result = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(tmp_path))
    assert result.exit_code != 0


@pytest.mark.skipif(os.name != "posix" or os.geteuid() == 0, reason="permissions do not bind root")
def test_train_command_read_only_directory_keeps_the_previous(tmp_path: Path, demos: Path) -> None:
    locked = tmp_path / "locked"
    locked.mkdir()
    out = previous(locked)
    locked.chmod(0o555)
    try:
        result = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(out))
    finally:
        locked.chmod(0o755)
    assert result.exit_code == 1 and "error[E006]" in result.stderr
    assert out.read_text() == "previous\n"


def test_trained_library_matches_the_schema(library: dict[str, Any], demos: Path) -> None:
    jsonschema = pytest.importorskip("jsonschema")
    schema = json.loads(
        (ROOT / "hitabc" / "library" / "schemas" / "library.schema.json").read_text()
    )
    for learner in ("tree", "knn"):
        trained = json.loads(dumps(train_library(typed(library), [demos], learner).to_json()))
        jsonschema.validate(trained, schema)


def test_train_command_shows_progress_for_many_slots(
    tmp_path: Path, demos: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(cli_module, "PROGRESS_MIN_SLOTS", 2)
    monkeypatch.setattr(cli_module, "on_terminal", lambda: True)  # bars only on a terminal
    result = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(tmp_path / "t.json"))
    assert result.exit_code == 0 and "training" in result.stderr
    monkeypatch.setattr(cli_module, "PROGRESS_MIN_SLOTS", 20)
    quiet = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(tmp_path / "t.json"))
    assert "training" not in quiet.stderr
    monkeypatch.setattr(cli_module, "PROGRESS_MIN_SLOTS", 2)
    monkeypatch.setattr(cli_module, "on_terminal", lambda: False)
    logged = run_cli("train", str(COLUMN), "--demos", str(demos), "-o", str(tmp_path / "t.json"))
    assert "training" not in logged.stderr  # no bar in a log


def test_explain_command(tmp_path: Path, library: dict[str, Any]) -> None:
    lib = tmp_path / "column.json"
    save_library(library, lib)
    result = run_cli("explain", str(lib))
    assert result.exit_code == 0 and result.stdout.count("behavior ") == len(library["behaviors"])
    result = run_cli("explain", str(lib), "--behavior", "GotoAvod")
    assert result.exit_code == 1 and "did you mean 'GotoAvoid'" in result.stderr
    result = run_cli("explain", str(tmp_path / "missing.json"))
    assert result.exit_code == 1 and "error[E006]" in result.stderr


# -- reads: a state learned from some of the features ----------------------------------------
def test_a_state_with_reads_learns_from_those_features_only(
    tmp_path: Path, library: dict[str, Any]
) -> None:
    """FormLine's MoveMids reads MidsBetween alone (line.hitab): samples in which another
    feature (TailBehind) happens to separate the switches as well as MidsBetween does still
    train a tree on MidsBetween, which then decides alone wherever TailBehind is."""
    b = library["behaviors"]["FormLine"]
    assert b["reads"]["MoveMids"] == ["MidsBetween(T, H)"]
    assert b["features"] == ["Done", "HeadDone", "MidsDone", "MidsBetween(T, H)", "TailBehind(T)"]
    # (Done, HeadDone, MidsDone, MidsBetween, TailBehind): the Tail happened to be at 170
    # while the Mids were far, and at 179 when they came near.
    rows = [
        Sample("FormLine", 0, i, "0", "MoveMids", nxt, kind, (0.0, 1.0, 0.0, mids, angle))
        for i, (mids, angle, nxt, kind) in enumerate(
            [
                (9.0, 170.0, "MoveMids", CONTINUE),
                (2.7, 170.0, "MoveMids", CONTINUE),
                (2.3, 179.0, "SpreadMids", SWITCH),
                (0.9, 179.0, "SpreadMids", SWITCH),
            ]
        )
    ]
    write_demo_csv(tmp_path / "FormLine.csv", typed(library), "FormLine", rows)
    for seed in range(4):  # whichever tie the tree breaks
        slot = train_library(typed(library), [tmp_path], seed=seed).to_json()["behaviors"][
            "FormLine"
        ]["transitions"]["MoveMids"]
        assert slot["inputs"] == [{"feature": 3, "transform": "identity"}]
        predict = predictor_from_slot(Slot.from_json(slot))
        got = predict(np.array([[0.0, 1.0, 0.0, 2.0, 170.0], [1.0, 0.0, 1.0, 5.0, 179.0]]))
        assert [slot["classes"][g] for g in got] == ["SpreadMids", "MoveMids"]
    # A state without a reads line still reads every feature.
    assert "Start" not in b["reads"]


def test_a_library_whose_reads_name_no_feature_is_refused(library: dict[str, Any]) -> None:
    from hitabc.core.errors import LibraryError

    doc = json.loads(dumps(library))
    doc["behaviors"]["FormLine"]["reads"]["MoveMids"] = ["GapRange(CF)"]
    with pytest.raises(LibraryError, match="reads must map its states to lists of its features"):
        parse_library(json.dumps(doc))
    doc["behaviors"]["FormLine"]["reads"] = {"Done": ["Done"]}
    with pytest.raises(LibraryError, match="reads must map"):
        parse_library(json.dumps(doc))
