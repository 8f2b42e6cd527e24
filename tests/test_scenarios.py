"""Scenarios at run time: the world a scenario lays out (field, markers per seed, obstacles,
placement), its tests judged with the hold, the trace of a run, and `run --scenario`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from hitabc.cli import cli
from hitabc.compiler.pipeline import library_from
from hitabc.runtime.primitives import sense_ahead
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.reference_primitives import sense_ahead_ref
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.simulate import EpisodeSpec, judge_many, run_episode, scenario_of
from hitabc.runtime.success import HoldTracker
from hitabc.runtime.world import World

ROOT = Path(__file__).resolve().parents[1]
FORAGE = ROOT / "specs" / "forage" / "trainer.hitab"

SPEC = """hitab 1
use "{robot}"
target Home = marker "Home"
behavior GoHome for Robot {{
    states   MoveToward(Home), Stop
    features DistanceTo(Home)
    transitions {{
        Start      -> MoveToward
        MoveToward -> Stop when DistanceTo(Home) < 8
    }}
}}
scenario Walk {{
    entry    GoHome
    field    100 x 60
    marker   Home at (85, 30)
    obstacle circle at (50, 30) radius 6
    obstacle box (60, 0) to (64, 20)
    place    Robot 5 in (5, 20) to (15, 40) line heading 0
    success  all Robot in state Stop hold 20
    failure  Max(DistanceTo(Home) over Robot) > 500
    steps    600
}}
scenario Scatter {{
    entry    GoHome
    field    100 x 60
    marker   Home in (70, 20) to (90, 40)
    place    Robot 3 grid
}}
"""


@pytest.fixture(scope="module")
def program(tmp_path_factory: pytest.TempPathFactory) -> RuntimeProgram:
    folder = tmp_path_factory.mktemp("walk")
    robot = ROOT / "specs" / "formations" / "robot.hitab"
    (folder / "walk.hitab").write_text(SPEC.format(robot=robot), "utf-8")
    return RuntimeProgram(library_from(str(folder / "walk.hitab")))


def world_of(program: RuntimeProgram, seed: int, name: str = "Walk") -> World:
    sc = scenario_of(program, name)
    return build_scenario(program, "GoHome", {}, np.random.default_rng(seed), scenario=sc).world


def test_the_scenario_lays_out_field_markers_obstacles_and_a_line(program: RuntimeProgram) -> None:
    w = world_of(program, 1)
    assert (w.params.width, w.params.height) == (100.0, 60.0)
    assert w.obstacles.tolist() == [[50.0, 30.0, 6.0]]
    assert w.boxes.tolist() == [[60.0, 0.0, 64.0, 20.0]]
    assert np.allclose(w.pos[:, 0], 10.0) and np.allclose(w.pos[:, 1], [22, 26, 30, 34, 38])
    assert np.allclose(w.heading, 0.0)
    assert w.markers["Home"] == (85.0, 30.0)


def test_a_random_marker_is_reproducible_per_seed(program: RuntimeProgram) -> None:
    home = world_of(program, 3, "Scatter").markers["Home"]
    assert home == world_of(program, 3, "Scatter").markers["Home"]
    assert home != world_of(program, 4, "Scatter").markers["Home"]
    assert 70 <= home[0] <= 90 and 20 <= home[1] <= 40


def test_agents_cannot_enter_a_box_and_both_implementations_see_it() -> None:
    w = World.from_arrays([[5.0, 5.0], [61.0, 10.0]], heading=[0.0, 0.0])
    w.boxes = np.array([[6.0, 4.0, 8.0, 6.0], [60.0, 0.0, 64.0, 20.0]])
    w._keep_in_bounds()
    assert w.pos[1, 0] < 60.0 - w.params.radius + 1e-9  # pushed out through the nearest side
    w.pos[1] = (30.0, 30.0)
    dist, bearing, who = sense_ahead(w, np.arange(2))
    assert dist[0] == pytest.approx(1.0) and who[0] == -1
    assert [sense_ahead_ref(w, i)[0] for i in range(2)] == pytest.approx(list(dist))


def test_the_run_succeeds_once_its_test_has_held(program: RuntimeProgram) -> None:
    (o,) = judge_many(program, [EpisodeSpec("GoHome", seed=2, scenario="Walk")])
    assert o.success and o.reason == "held" and o.hold == 20
    assert o.first_met is not None and o.steps == o.success_tick + 19


def test_a_hold_longer_than_the_run_fails_with_its_reason(program: RuntimeProgram) -> None:
    o, _ = run_episode(
        program, EpisodeSpec("GoHome", seed=2, steps=400, scenario="Walk", hold=10_000)
    )
    assert not o.success and "step limit" in o.reason


def test_hold_tracker_counts_a_broken_streak() -> None:
    t = HoldTracker(3)
    met = [False, True, True, False, True, True, True]
    assert [t.update(k, m) for k, m in enumerate(met, 1)] == [False] * 6 + [True]
    assert (t.first_met, t.streak_start, t.breaks) == (2, 5, 1)
    t2 = HoldTracker(5)
    for k, m in enumerate([True, True, False], 1):
        t2.update(k, m)
    assert t2.reason(3) == "met at tick 1 but broke at tick 3 (held at most 2 of 5 ticks)"


def test_run_scenario_traces_the_final_tick_and_the_controllers(tmp_path: Path) -> None:
    trace = tmp_path / "t.jsonl"
    result = CliRunner().invoke(
        cli,
        [
            "run",
            str(ROOT / "specs" / "guard" / "trainer.hitab"),
            "--scenario",
            "Guard",
            "--seed",
            "3",
            "-q",
            "--trace",
            str(trace),
            "--trace-every",
            "1000",
        ],
    )
    assert result.exit_code == 0, result.output
    assert result.output.startswith("Guard: success after 317 ticks")
    lines = trace.read_text().splitlines()
    header = json.loads(lines[0])
    assert header["format"] == "hitabc-trace" and header["version"] == 2
    rows = [json.loads(x) for x in lines[1:]]
    assert {r["tick"] for r in rows} == {317}  # only the last: 317 is no multiple of 1000
    kinds = [r["kind"] for r in rows]
    assert kinds.count("agent") == 5 and kinds.count("controller") == 1
    ctl = rows[-1]
    assert ctl["type"] == "Watch" and ctl["state"] == "Halt" and ctl["path"] == "Guard@Watch/Halt"


def test_run_scenario_that_fails_exits_1() -> None:
    result = CliRunner().invoke(
        cli, ["run", str(FORAGE), "--scenario", "Forage", "--steps", "50", "-q"]
    )
    assert result.exit_code == 1
    assert "Forage: failure after 50 ticks" in result.output and "never met" in result.output


def test_an_unknown_scenario_is_reported_with_a_suggestion() -> None:
    result = CliRunner().invoke(cli, ["run", str(FORAGE), "--scenario", "Forag", "-q"])
    assert result.exit_code == 1
    assert "no scenario 'Forag' (did you mean 'Forage'?)" in result.output


def test_primitives_load_from_a_file_path(tmp_path: Path) -> None:
    from hitabc.runtime.primitives import FEATURES, load_user_module, unregister

    path = tmp_path / "wall_primitives.py"
    path.write_text(
        "import numpy as np\n"
        "from hitabc.runtime.primitives import register_feature\n"
        "def wall(world, idx):\n"
        "    x = world.pos[idx, 0]\n"
        "    return np.minimum(x, world.params.width - x)\n"
        "register_feature('WallGap', (), wall, 'Gap to a side wall.', 'world units, >= 0')\n",
        "utf-8",
    )
    try:
        (spec,) = load_user_module(str(path))
        assert spec.name == "WallGap"
        w = World.from_arrays([[10.0, 50.0], [70.0, 50.0]])
        assert FEATURES["WallGap"](w, np.arange(2)).tolist() == [10.0, 30.0]
    finally:
        unregister("WallGap")
