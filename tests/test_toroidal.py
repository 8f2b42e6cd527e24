"""Sensing on a toroidal field (`field W x H toroidal`): targets are the images nearest the
agent that asks, closest agents are ranked by their distances the short way round, and the
per-agent oracle agrees."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import run_cli

from hitabc.library.model import Target
from hitabc.runtime.primitives import FEATURES
from hitabc.runtime.reference_primitives import closest_ref, resolve_ref
from hitabc.runtime.targets import TargetResolver
from hitabc.runtime.world import World, WorldParams

CLOSEST = Target("closest", scope="parent", rank=1)
SECOND = Target("closest", scope="parent", rank=2)
HOME = Target("marker", name="Home")


def _world(toroidal: bool) -> World:
    """Agent 0 near the west edge, 1 near the east edge (4 units away round the edge), 2 in
    the middle; a marker near the north-east corner."""
    params = WorldParams(width=100.0, height=50.0, toroidal=toroidal)
    return World.from_arrays(
        [(2.0, 25.0), (98.0, 25.0), (40.0, 25.0)],
        heading=[0.0, 0.0, 0.0],
        controller=[0, 0, 0],
        group=[0, 0, 0],
        params=params,
        markers={"Home": (97.0, 48.0)},
    )


@pytest.mark.parametrize("toroidal", [False, True])
def test_closest_agents_are_found_the_short_way_round(toroidal: bool) -> None:
    w = _world(toroidal)
    idx = np.arange(3)
    first = TargetResolver(w).resolve(CLOSEST, idx).index.tolist()
    second = TargetResolver(w).resolve(SECOND, idx).index.tolist()
    assert first == ([1, 0, 0] if toroidal else [2, 2, 0])
    assert second == ([2, 2, 1] if toroidal else [1, 0, 1])
    assert [closest_ref(w, i, "parent", -1, 1) for i in idx] == first
    assert [closest_ref(w, i, "parent", -1, 2) for i in idx] == second


def test_distance_and_angle_read_the_nearest_image() -> None:
    w = _world(True)
    idx = np.array([0, 1])
    resolver = TargetResolver(w)
    mate = resolver.resolve(CLOSEST, idx)
    # Agent 0 sees agent 1 just west of it, across the edge; agent 1 sees 0 just east.
    assert mate.pos.tolist() == [[-2.0, 25.0], [102.0, 25.0]]
    distance = FEATURES["DistanceTo"](w, idx, mate)
    assert distance.tolist() == pytest.approx([4.0, 4.0])
    angle = FEATURES["AngleTo"](w, idx, mate)
    assert angle.tolist() == pytest.approx([180.0, 0.0])
    home = resolver.resolve(HOME, np.array([0]))
    # (97, 48) from (2, 25): 5 west and 23 north the short way.
    assert home.pos.tolist() == [[-3.0, 48.0]]
    ref = resolve_ref(w, HOME, 0)
    assert (ref.x, ref.y) == (-3.0, 48.0)


def test_a_walled_field_senses_straight_across() -> None:
    w = _world(False)
    mate = TargetResolver(w).resolve(SECOND, np.array([0]))
    assert mate.pos.tolist() == [[98.0, 25.0]]
    assert FEATURES["DistanceTo"](w, np.array([0]), mate).tolist() == [96.0]


def test_a_run_on_a_toroidal_field_goes_the_short_way(tmp_path) -> None:
    spec = tmp_path / "torus.hitab"
    spec.write_text(
        "hitab 1\n"
        "agent Robot { atomic MoveToward(X), Stop feature DistanceTo(X) }\n"
        'target Home = marker "Home"\n'
        "behavior GoHome for Robot {\n"
        "    states   MoveToward(Home), Stop\n"
        "    features DistanceTo(Home)\n"
        "    transitions {\n"
        "        Start      -> MoveToward\n"
        "        MoveToward -> Stop when DistanceTo(Home) < 3\n"
        "    }\n"
        "}\n"
        "scenario Wrap {\n"
        "    entry   GoHome\n"
        "    field   200 x 40 toroidal\n"
        "    marker  Home at (195, 20)\n"
        "    place   Robot 1 in (4, 18) to (6, 22) heading 0\n"
        "    success distance(Robot, Home) < 3.5 and all Robot in state Stop hold 2\n"
        "    steps   400\n"
        "}\n"
    )
    result = run_cli("run", str(spec), "--scenario", "Wrap", "--seed", "1", "-q")
    # 10 units west across the edge, not 190 east: done in a few dozen ticks.
    assert result.exit_code == 0, result.output
    ticks = int(result.output.split("success after ")[1].split(" ")[0])
    assert ticks < 60
