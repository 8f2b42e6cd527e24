"""The executor: each rule of docs/execution.md on tiny specs, and the vectorised engine
against the per-agent reference executor on small worlds, step for step."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from conftest import typed

from hitabc.compiler import compile_program
from hitabc.core.errors import RunError
from hitabc.model.check import load_valid
from hitabc.runtime.engine import Engine, aggregate
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.reference import ReferenceEngine
from hitabc.runtime.scenario import build_scenario, parse_counts

ROOT = Path(__file__).resolve().parents[1]
SEMANTICS = ROOT / "tests" / "specs" / "semantics.hitab"
TRAINER = ROOT / "specs" / "formations" / "trainer"


def program_of(path: Path) -> RuntimeProgram:
    return RuntimeProgram(typed(compile_program(load_valid([str(path)]).program)))


@pytest.fixture(scope="module")
def sem() -> RuntimeProgram:
    return program_of(SEMANTICS)


def engine(program: RuntimeProgram, entry: str, counts: dict[str, int], seed: int = 0) -> Engine:
    return Engine(program, build_scenario(program, entry, counts, np.random.default_rng(seed)))


def place(e: Engine, i: int, x: float, y: float, heading: float = 0.0) -> None:
    e.world.pos[i] = (x, y)
    e.world.heading[i] = heading
    e.world.invalidate()


def leaf(e: Engine, i: int) -> tuple[str, str]:
    b, s = e.leaf_names()
    return b[i], s[i]


def test_a_tick_senses_decides_then_acts(sem: RuntimeProgram) -> None:
    e = engine(sem, "Walk", {"*": 1})
    goal = e.world.markers["HomeBase"]
    place(e, 0, goal[0] + 20, goal[1], np.pi)  # facing the goal
    e.step()  # Start's transition enters Go, and Go moves in the same tick
    assert leaf(e, 0) == ("Walk", "Go")
    assert e.world.pos[0, 0] == pytest.approx(goal[0] + 19.5)
    e.step()
    assert e.world.pos[0, 0] == pytest.approx(goal[0] + 19.0)


def test_done_sets_the_flag_and_returns_to_start(sem: RuntimeProgram) -> None:
    e = engine(sem, "Walk", {"*": 1})
    goal = e.world.markers["HomeBase"]
    place(e, 0, goal[0] + 3, goal[1], np.pi)  # already near: Forward -> Done at once
    e.step()
    e.step()
    assert bool(e.agents.done[0, 0])
    assert leaf(e, 0) == ("Walk", "Start")
    assert e.top_done()


def test_a_state_without_transitions_stays(sem: RuntimeProgram) -> None:
    e = engine(sem, "Stuck", {"*": 2})
    e.run(20)
    assert [leaf(e, i) for i in range(2)] == [("Stuck", "Stop")] * 2


def test_parent_sees_child_done_in_the_same_tick(sem: RuntimeProgram) -> None:
    e = engine(sem, "Twice", {"*": 1})
    goal = e.world.markers["HomeBase"]
    place(e, 0, goal[0] + 3, goal[1], np.pi)
    e.step()  # Twice: Start -> Walk (child starts in Start)
    e.step()  # Walk: Start -> Go
    assert leaf(e, 0) == ("Walk", "Go")
    e.step()  # Walk: Go -> Done; Twice reads Done = 1 in this same tick -> Stop
    assert leaf(e, 0) == ("Twice", "Stop")
    assert int(e.agents.depth[0]) == 1  # the child level is gone, with its flag
    assert not bool(e.agents.done[0, 1])


def test_joint_directs_groups_and_continuation_leaves_them(sem: RuntimeProgram) -> None:
    e = engine(sem, "Lead2", {"Front": 2, "Back": 3})
    e.step()  # controller: Start -> Go, directing Front to Walk; Back continues (nothing)
    groups = e.world.group
    for i in range(e.world.n):
        expected = ("Walk", "Start") if groups[i] == 0 else ("-", "-")
        assert leaf(e, i) == expected


def test_done_member_stops_the_group_with_its_flag_set(sem: RuntimeProgram) -> None:
    e = engine(sem, "Lead2", {"Front": 1, "Back": 1})
    goal = e.world.markers["HomeBase"]
    front = int(np.flatnonzero(e.world.group == 0)[0])
    place(e, front, goal[0] + 2, goal[1], np.pi)
    # Go -> Both (Front done) -> Quit (Front: Done member) -> Done
    for _ in range(8):
        e.step()
        if e.top_done():
            break
    assert e.top_done() and e.tick == 5
    assert int(e.agents.depth[front]) == 0 and bool(e.agents.done[front, 0])


def test_group_features_aggregate_and_empty_groups_read_zero(sem: RuntimeProgram) -> None:
    e = engine(sem, "Lead2", {"Front": 1, "Back": 0})
    inst = e.program.instances[int(e.ctls.inst[0, 0])]
    X = e.features(e.ctls, inst, 0, np.array([0]), is_agent=False)
    names = [f.label for f in inst.features]
    values = dict(zip(names, X[0], strict=True))
    assert values["BackNear"] == 0.0  # the Back group is empty
    goal = np.array(e.world.markers["HomeBase"])
    assert values["AllNear"] == pytest.approx(float(np.hypot(*(e.world.pos[0] - goal))))
    assert values["AllRange"] == 0.0
    assert values["AllSpread"] == 0.0


def test_group_features_agree_with_the_reference(sem: RuntimeProgram) -> None:
    """Every aggregator, over groups of several agents, as both executors compute it."""
    counts = {"Front": 2, "Back": 3}
    fast = engine(sem, "Lead2", counts, seed=4)
    ref = ReferenceEngine(sem, build_scenario(sem, "Lead2", counts, np.random.default_rng(4)))
    inst = fast.program.instances[int(fast.ctls.inst[0, 0])]
    X = fast.features(fast.ctls, inst, 0, np.array([0]), is_agent=False)[0]
    expected = [ref.group_feature(f, 0) for f in inst.features]
    assert X.tolist() == pytest.approx(expected, rel=1e-12)
    labels = [f.label for f in inst.features]
    assert X[labels.index("AllSpread")] > 0.0  # five agents at different distances


def test_aggregators() -> None:
    values = np.array([1.0, 5.0, 3.0, -2.0])
    owners = np.array([0, 0, 0, 2])
    assert aggregate("Max", values, owners, 3).tolist() == [5.0, 0.0, -2.0]
    assert aggregate("Min", values, owners, 3).tolist() == [1.0, 0.0, -2.0]
    assert aggregate("Average", values, owners, 3).tolist() == [3.0, 0.0, -2.0]
    assert aggregate("Range", values, owners, 3).tolist() == [4.0, 0.0, 0.0]
    assert aggregate("Sum", values, owners, 3).tolist() == [9.0, 0.0, -2.0]
    # std / mean: owner 0 has mean 3 and population std sqrt(8/3); one value varies by 0.
    variation = aggregate("Variation", values, owners, 3)
    assert variation[0] == pytest.approx(np.sqrt(8.0 / 3.0) / 3.0)
    assert variation[1:].tolist() == [0.0, 0.0]
    # A zero mean reads 0, not a division by zero.
    assert aggregate("Variation", np.array([-1.0, 1.0]), np.array([0, 0]), 1).tolist() == [0.0]


def test_nested_controllers_run_to_done(sem: RuntimeProgram) -> None:
    e = engine(sem, "Command", {"Pairs": 3, "Front": 1, "Back": 2})
    assert len(e.ctl_parent) == 4 and e.world.n == 9
    for _ in range(400):
        e.step()
        if e.top_done():
            break
    assert e.top_done()


def test_unknown_entry_and_group_are_clear_errors(sem: RuntimeProgram) -> None:
    with pytest.raises(RunError, match="unknown entry 'Nope'"):
        engine(sem, "Nope", {})
    with pytest.raises(RunError, match="'Middle' is not a group"):
        engine(sem, "Lead2", {"Middle": 2})
    with pytest.raises(RunError, match="not a whole number"):
        parse_counts("Mid=x")


def _stacks(e: Engine) -> list[list[tuple[int, int]]]:
    out = []
    for st in (e.agents, e.ctls):
        for i in range(len(st.depth)):
            out.append([(int(st.inst[i, k]), int(st.state[i, k])) for k in range(int(st.depth[i]))])
    return out


@pytest.mark.parametrize(
    ("spec", "entry", "counts"),
    [
        (TRAINER / "column.hitab", "Column", {"Mid": 3}),
        (TRAINER / "row.hitab", "Row", {"Mid": 4}),
        (TRAINER / "echelon_left.hitab", "EchelonLeft", {"Mid": 0}),
        (SEMANTICS, "Command", {"Pairs": 2, "Front": 2, "Back": 1}),
    ],
)
@pytest.mark.parametrize("seed", [0, 1])
def test_vectorised_engine_agrees_with_the_reference(
    spec: Path, entry: str, counts: dict[str, int], seed: int
) -> None:
    _agree(program_of(spec), entry, counts, seed, 150)


def test_the_engines_agree_through_a_whole_crowded_formation() -> None:
    """A dense start (16 square units per agent) and the run to the end: the Mids crowd,
    push along the line (Lane), settle by midpoints on it and finish, so every motion
    primitive of the formations and the collision holding-back are compared. (Seed 9: with
    seed 3, used before the sense-decide-act tick, a Mid settling by MoveToMidpointOn meets
    a goal exactly abeam, 8e-16 behind it in one engine, and the two take either way.)"""
    program = program_of(TRAINER / "column.hitab")
    used = _agree(program, "Column", {"Mid": 8}, 9, 700, area=16.0)
    assert {
        "Lane",
        "Stay",
        "MoveToLine",
        "Centre",
        "Retreat",
        "Farther",
        "Closer",
        "OrbitNeg",
    } <= used, used


@pytest.mark.parametrize("seed, orbit", [(0, "OrbitNeg"), (1, "Orbit")])
def test_the_engines_agree_while_the_tail_realigns(seed: int, orbit: str) -> None:
    """LineDrill leaves the Tail off straight behind the Head, on one side or the other, and
    FormLine circles it back: both ways round are compared."""
    program = program_of(TRAINER / "line.hitab")
    assert orbit in _agree(program, "LineDrill", {"Mid": 3}, seed, 600)


def _agree(
    program: RuntimeProgram,
    entry: str,
    counts: dict[str, int],
    seed: int,
    ticks: int,
    area: float | None = None,
) -> set[str]:
    """Step both engines together; the names of the agents' states seen on the way."""
    fast = Engine(
        program, build_scenario(program, entry, counts, np.random.default_rng(seed), spacing=area)
    )
    ref = ReferenceEngine(
        program, build_scenario(program, entry, counts, np.random.default_rng(seed), spacing=area)
    )
    used: set[str] = set()
    for tick in range(ticks):
        fast.step()
        ref.step()
        assert np.abs(fast.world.pos - ref.world.pos).max() <= 1e-9, f"tick {tick}"
        assert np.abs(fast.world.heading - ref.world.heading).max() <= 1e-9, f"tick {tick}"
        assert _stacks(fast) == ref.stacks(), f"tick {tick}"
        used.update(fast.leaf_names()[1])
        if fast.top_done():
            break
    return used
