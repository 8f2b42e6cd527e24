"""The shipped demonstrations train behaviors that do their jobs: each individual behavior,
trained from specs/formations/demos/ and run alone from random starts, is measured, and the
held-out switches of a demonstration are reproduced by what the others taught."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from hitabc.compiler import compile_program
from hitabc.learning.demonstrate import trainer_rules
from hitabc.learning.train import train_library
from hitabc.model.check import load_valid
from hitabc.runtime.primitives import FEATURES
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
DEMOS = ROOT / "specs" / "formations" / "demos"
SOLO = """hitab 1
use "{behaviors}"
behavior GoHome   = GotoAvoid(X: Goal)
behavior FaceHome = AlignFront(X: Goal)
"""


@pytest.fixture(scope="module")
def solo(tmp_path_factory: pytest.TempPathFactory) -> RuntimeProgram:
    """GotoAvoid and AlignFront, trained from the shipped demonstrations, on their own."""
    spec = tmp_path_factory.mktemp("solo") / "solo.hitab"
    spec.write_text(SOLO.format(behaviors=ROOT / "specs" / "formations" / "behaviors.hitab"))
    lib = compile_program(load_valid([str(spec)]).program)
    trained = train_library(lib, [DEMOS / "GotoAvoid.csv", DEMOS / "AlignFront.csv"])
    return RuntimeProgram(trained)


@pytest.mark.parametrize("seed", range(8))
def test_trained_gotoavoid_reaches_the_goal_and_finishes(solo: RuntimeProgram, seed: int) -> None:
    result = simulate(solo, "GoHome", {"*": 1}, 600, seed=seed)
    w = result.engine.world
    goal = np.array(w.markers["HomeBase"])
    assert result.done, f"not Done after {result.steps} ticks"
    assert float(np.hypot(*(w.pos[0] - goal))) <= 2.0


def test_trained_gotoavoid_agents_never_overlap_on_the_way(solo: RuntimeProgram) -> None:
    gaps: list[float] = []

    def watch(engine: Any) -> None:
        p = engine.world.pos
        d = np.hypot(*(p[:, None, :] - p[None, :, :]).transpose(2, 0, 1))
        gaps.append(float(d[np.triu_indices(len(p), 1)].min()))

    simulate(solo, "GoHome", {"*": 6}, 400, seed=3, until_done=False, on_tick=watch)
    assert min(gaps) >= 2 * 0.5 - 1e-6  # bodies of radius 0.5 never overlap


@pytest.mark.parametrize("seed", range(8))
def test_trained_alignfront_faces_the_goal(solo: RuntimeProgram, seed: int) -> None:
    result = simulate(solo, "FaceHome", {"*": 1}, 100, seed=seed)
    engine = result.engine
    idx = np.array([0])
    angle = FEATURES["AngleTo"](engine.world, idx, engine.resolve("Goal", idx))[0]
    assert result.done and abs(angle) <= 5.0


def test_trained_column_spreads_its_mids_evenly() -> None:
    """SpreadBetween (with the rest of the column) leaves even gaps along the line."""
    from hitabc.formations.metrics import formation_metrics

    lib = compile_program(load_valid([str(ROOT / "specs/formations/formations.hitab")]).program)
    program = RuntimeProgram(train_library(lib, [DEMOS]))
    formed = 0
    for seed in range(4):
        w = simulate(program, "Column", {"Mid": 5}, 3000, seed=seed).engine.world
        m = formation_metrics(w.pos, w.heading, 0, 1, w.markers["HomeBase"], 180.0)
        formed += m.spacing_cv <= 0.35 and m.line_deviation <= 1.0
    assert formed >= 3


def _rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


#: Trainer rules no episode shows: an agent already done when it starts (a formation's
#: controller is: its sessions go on after Done, --stay, and show it going back there), and
#: a Mid associating with a neighbour (a Mid on a straight line always has an endpoint
#: closer in direction, see docs/results.md). SpreadBetween's Centre -> Rejoin (a Mid pushed
#: more than 1.2 off the line while it centres) is shown by no episode of its session and
#: asked for by no correction: Centre's own target lies on the line, and from Open, where
#: a Mid goes when both its nearest agents lie on one side, Rejoin is shown.
NEVER_SHOWN = {
    ("GotoAvoid", "Start", "Done"),
    ("FaceAwayFrom", "Start", "Done"),
    ("SpreadBetween", "Centre", "Rejoin"),
    ("LineAssoc", "Start", "WithMate"),
    ("LineAssoc", "WithMate", "Done"),
}


def test_the_shipped_demonstrations_show_every_rule_of_the_trainer() -> None:
    """What is never shown is never learned: every rule of the trainer script that leaves a
    state is a switch of the shipped demonstrations, but for the few no episode can show."""
    trainer = compile_program(
        load_valid([str(ROOT / "specs/formations/trainer/formations.hitab")]).program
    )
    missing = set()
    for path in sorted(DEMOS.glob("*.csv")):
        behavior = path.stem
        shown = {(r["state"], r["next_state"]) for r in _rows(path) if r["kind"] == "switch"}
        rules = trainer_rules(trainer["behaviors"][behavior])
        missing |= {(behavior, state, to) for state, to in rules - shown}
    assert missing == NEVER_SHOWN


def test_trained_lineassoc_associates_as_demonstrated() -> None:
    """The trainer-only entry ColumnThenAssoc forms the column, then every Mid runs LineAssoc
    (learned from the shipped demonstrations): each associates with the Tail (X) when its
    closest Mid lies away from the Tail, else with the Head (Y) when that Mid lies away from
    the Head, else with that Mid."""
    trainer = ROOT / "specs" / "formations" / "trainer" / "formations.hitab"
    lib = compile_program(load_valid([str(trainer)]).program)
    program = RuntimeProgram(train_library(lib, [DEMOS / "LineAssoc.csv"]))
    assert program.library["behaviors"]["LineAssoc"]["transitions"]["Start"]["source"] == (
        "trained"
    )
    checked = 0
    for seed in range(3):
        result = simulate(program, "ColumnThenAssoc", {"Mid": 4}, 4000, seed=seed)
        assert result.done
        e = result.engine
        w = e.world
        mids = np.flatnonzero(w.group == 2)
        tail, head = int(np.flatnonzero(w.group == 1)[0]), int(np.flatnonzero(w.group == 0)[0])
        mate = e.resolve("Mate", mids).index
        ds_t = FEATURES["DirectionSimilarity"](
            w, mids, e.resolve("Mate", mids), e.resolve("T", mids)
        )
        ds_h = FEATURES["DirectionSimilarity"](
            w, mids, e.resolve("Mate", mids), e.resolve("H", mids)
        )
        expected = np.where(ds_t < 0, tail, np.where(ds_h < 0, head, mate))
        assert w.assoc_valid[mids].all()
        assert w.assoc_agent[mids].tolist() == expected.tolist()
        checked += len(mids)
    assert checked == 12
