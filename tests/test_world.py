"""The world: random placement, the motion step (clipping, wrapping, clamping, collisions),
the neighbour cache, and agreement with the per-agent reference motion."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
from scipy.spatial.distance import pdist

from hitabc.core.errors import RunError
from hitabc.library.model import Target
from hitabc.runtime import contacts as contacts_module
from hitabc.runtime.primitives import FEATURES
from hitabc.runtime.reference_primitives import nearest_neighbour_ref, step_motion_ref
from hitabc.runtime.targets import TargetResolver
from hitabc.runtime.world import World, WorldParams, wrap_angle

SMALL = WorldParams(width=20.0, height=20.0)


def one_agent(x: float, y: float, heading: float, params: WorldParams = SMALL) -> World:
    return World.from_arrays([[x, y]], heading=[heading], params=params)


def min_gap(world: World) -> float:
    return float(pdist(world.pos).min())


def test_wrap_angle_range_is_half_open() -> None:
    a = wrap_angle(np.array([np.pi, -np.pi, 3 * np.pi, 0.0, -0.5, 2 * np.pi + 0.25]))
    np.testing.assert_allclose(a, [np.pi, np.pi, np.pi, 0.0, -0.5, 0.25], atol=1e-12)
    assert np.all((a > -np.pi) & (a <= np.pi))


def test_scatter_is_deterministic_and_overlap_free() -> None:
    w1 = World.scatter([30, 10], np.random.default_rng(7), SMALL, margin=1.0)
    w2 = World.scatter([30, 10], np.random.default_rng(7), SMALL, margin=1.0)
    np.testing.assert_array_equal(w1.pos, w2.pos)
    np.testing.assert_array_equal(w1.heading, w2.heading)
    assert list(np.bincount(w1.agent_type)) == [30, 10]
    assert min_gap(w1) > 2 * SMALL.radius
    assert w1.pos.min() >= 1.0 + SMALL.radius and w1.pos.max() <= 20.0 - 1.5
    assert np.all((w1.heading > -np.pi) & (w1.heading <= np.pi))
    assert np.all(w1.controller == -1) and not w1.assoc_valid.any()


def test_scatter_avoids_obstacles() -> None:
    obstacles = np.array([[10.0, 10.0, 4.0], [3.0, 3.0, 1.5]])
    w = World.scatter([60], np.random.default_rng(3), SMALL, obstacles=obstacles)
    for cx, cy, cr in obstacles:
        assert np.hypot(*(w.pos - (cx, cy)).T).min() > cr + SMALL.radius


def test_scatter_refuses_an_impossible_crowd() -> None:
    with pytest.raises(RunError, match="crowded"):
        World.scatter(
            [200], np.random.default_rng(0), WorldParams(width=8, height=8), max_rounds=20
        )


def test_turn_is_clipped_to_the_turn_rate() -> None:
    w = World.from_arrays([[5, 5], [10, 10], [15, 15]], heading=[0, 0, 0], params=SMALL)
    w.step_motion(np.zeros(3), np.array([1.0, -1.0, 0.1]))
    np.testing.assert_allclose(w.heading, [SMALL.turn_rate, -SMALL.turn_rate, 0.1])


def test_speed_is_clipped_and_motion_follows_the_new_heading() -> None:
    w = World.from_arrays([[5, 5], [10, 10]], heading=[0, np.pi / 2], params=SMALL)
    w.step_motion(np.array([3.0, -0.2]), np.zeros(2))
    np.testing.assert_allclose(w.pos, [[5.5, 5.0], [10.0, 9.8]], atol=1e-12)
    w = one_agent(5, 5, 0.0)
    w.step_motion(np.array([0.5]), np.array([math.radians(15)]))
    a = math.radians(15)
    np.testing.assert_allclose(w.pos[0], [5 + 0.5 * math.cos(a), 5 + 0.5 * math.sin(a)])


def test_heading_wraps_across_pi() -> None:
    w = one_agent(5, 5, math.pi - 0.1)
    w.step_motion(np.zeros(1), np.array([0.2]))
    assert w.heading[0] == pytest.approx(-math.pi + 0.1)
    w = one_agent(5, 5, -math.pi + 0.1)
    w.step_motion(np.zeros(1), np.array([-0.1]))
    assert w.heading[0] == pytest.approx(math.pi)


def test_agents_are_clamped_inside_the_field() -> None:
    w = World.from_arrays([[0.6, 10], [19.8, 19.8]], heading=[np.pi, np.pi / 4], params=SMALL)
    for _ in range(5):
        w.step_motion(np.full(2, 0.5), np.zeros(2))
    np.testing.assert_allclose(w.pos, [[0.5, 10], [19.5, 19.5]])


def test_collisions_leave_no_overlaps_in_a_crowded_world() -> None:
    params = WorldParams(width=30.0, height=30.0)
    rng = np.random.default_rng(11)
    w = World.scatter([300], rng, params)  # a third of the field covered
    target = np.array([15.0, 15.0])
    for _ in range(40):
        # Everyone drives at the centre: the worst case for piling up.
        to_centre = np.arctan2(*(target - w.pos).T[::-1])
        w.step_motion(np.full(w.n, 0.5), wrap_angle(to_centre - w.heading))
        assert min_gap(w) >= 2 * params.radius - 1e-6
    assert w.pos.min() >= params.radius and w.pos.max() <= 30.0 - params.radius


def test_coincident_agents_are_separated() -> None:
    w = World.from_arrays([[5, 5], [5, 5], [5, 5]], params=SMALL)
    w.step_motion(np.zeros(3), np.zeros(3))
    assert min_gap(w) >= 2 * SMALL.radius - 1e-6


def test_obstacles_push_agents_out() -> None:
    w = World.from_arrays([[7.0, 10.0]], heading=[0.0], params=SMALL, obstacles=[[10.0, 10.0, 2.0]])
    for _ in range(10):
        w.step_motion(np.full(1, 0.5), np.zeros(1))
        assert math.dist(w.pos[0], (10, 10)) >= 2.0 + SMALL.radius - 1e-9


def test_step_motion_is_deterministic() -> None:
    def run() -> World:
        rng = np.random.default_rng(5)
        w = World.scatter([100], rng, WorldParams(width=18, height=18))
        for _ in range(25):
            w.step_motion(rng.uniform(-0.5, 0.5, w.n), rng.uniform(-0.5, 0.5, w.n))
        return w

    a, b = run(), run()
    np.testing.assert_array_equal(a.pos, b.pos)
    np.testing.assert_array_equal(a.heading, b.heading)


def test_step_motion_matches_the_reference() -> None:
    rng = np.random.default_rng(2)
    w = World.scatter(
        [40], rng, WorldParams(width=12, height=12), obstacles=np.array([[6.0, 6.0, 1.0]])
    )
    ref = copy.deepcopy(w)
    for _ in range(15):
        speed, turn = rng.uniform(-0.6, 0.6, w.n), rng.uniform(-0.4, 0.4, w.n)
        w.step_motion(speed, turn)
        step_motion_ref(ref, list(speed), list(turn))
        np.testing.assert_allclose(w.pos, ref.pos, atol=1e-9)
        np.testing.assert_allclose(w.heading, ref.heading, atol=1e-12)


def test_nearest_neighbour_matches_brute_force_and_refreshes_each_tick() -> None:
    rng = np.random.default_rng(4)
    w = World.scatter([50], rng, SMALL)
    for _ in range(3):
        nn, nd = w.nearest_neighbour()
        for i in range(w.n):
            j, d = nearest_neighbour_ref(w, i)
            assert nn[i] == j and nd[i] == pytest.approx(d, abs=1e-12)
        w.step_motion(np.full(w.n, 0.5), rng.uniform(-0.3, 0.3, w.n))


def test_nearest_neighbour_of_a_lone_agent_is_none() -> None:
    nn, nd = one_agent(5, 5, 0).nearest_neighbour()
    assert nn[0] == -1 and math.isinf(nd[0])


def test_neighbour_ties_go_to_the_lower_index() -> None:
    w = World.from_arrays([[5, 5], [7, 5], [3, 5], [5, 7]], params=SMALL)
    index, dist = w.neighbours(3)
    assert list(index[0]) == [0, 1, 2]
    np.testing.assert_allclose(dist[0], [0, 2, 2])


@pytest.mark.parametrize("n", [0, 1, 2])
def test_tiny_worlds_step_and_sense(n: int) -> None:
    w = World.from_arrays([(5.0 + 3 * i, 5.0) for i in range(n)], params=SMALL)
    w.controller[:] = 0
    w.group[:] = 0
    w.step_motion(np.full(n, 0.5), np.zeros(n))
    nn, _ = w.nearest_neighbour()
    assert list(nn) == ([1, 0] if n == 2 else [-1] * n)
    idx = np.arange(n)
    for scope in ("mine", "parent"):
        got = TargetResolver(w).resolve(
            Target.from_json({"kind": "closest", "scope": scope, "rank": 2}), idx
        )
        assert not got.valid.any()
    assert FEATURES["Obstacle"](w, idx).shape == (n,)


def test_the_agent_that_runs_into_another_is_the_one_put_back() -> None:
    """One agent walks along a line and another steps into it from the side; with no push
    passes the contact goes straight to the holding back: the walker keeps its move, the one
    that ran into it is put back (both executors)."""
    params = WorldParams(width=20.0, height=20.0, collision_passes=0)
    start = [[5.0, 5.0], [5.5, 6.2]]
    headings = [0.0, -math.pi / 2]
    world = World.from_arrays(start, heading=headings, params=params)
    world.step_motion(np.array([0.5, 0.5]), np.zeros(2))
    np.testing.assert_allclose(world.pos, [[5.5, 5.0], [5.5, 6.2]], atol=1e-12)
    ref = World.from_arrays(start, heading=headings, params=params)
    step_motion_ref(ref, [0.5, 0.5], [0.0, 0.0])
    np.testing.assert_allclose(ref.pos, world.pos, atol=1e-12)


def test_pressing_puts_back_the_one_that_came_closer() -> None:
    before = np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [4.0, 0.0]])
    pos = np.array([[0.4, 0.0], [1.1, 0.0], [3.0, 0.3], [4.0, -0.3]])
    pairs = np.array([[0, 1], [2, 3]])
    # 0 closed 0.4 on 1, 1 opened 0.1: only 0; 2 and 3 moved across equally: both.
    assert sorted(contacts_module._pressing(pairs, pos, before).tolist()) == [0, 2, 3]
