"""Targets, features and atomic behaviors: the vectorised runtime against the per-agent
reference on random hierarchies, hand-built geometry with known answers, closed-loop
behavior checks, and the user-primitive registry."""

from __future__ import annotations

import copy
import dataclasses
import math
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from hitabc.core.catalog import BUILTIN_PRIMITIVES, Catalog, PrimitiveKind
from hitabc.core.errors import LibraryError, RunError
from hitabc.library.model import Target
from hitabc.runtime import geometry, targets
from hitabc.runtime import primitives as prim
from hitabc.runtime.primitives import ACTIONS, FEATURES
from hitabc.runtime.reference_primitives import (
    RefTarget,
    action_ref,
    feature_ref,
    resolve_ref,
)
from hitabc.runtime.targets import Resolved, TargetResolver
from hitabc.runtime.world import World, WorldParams

SMALL = WorldParams(width=20.0, height=20.0)
MARKERS = {"HomeBase": (4.0, 16.0), "Goal": (15.0, 5.0)}

TARGETS = [
    Target.from_json({"kind": "marker", "name": "HomeBase"}),
    Target.from_json({"kind": "marker", "name": "Goal"}),
    Target.from_json({"kind": "marker", "name": "Nowhere"}),
    Target.from_json({"kind": "self"}),
    Target.from_json({"kind": "associated"}),
    *(
        Target.from_json({"kind": "closest", "scope": "group", "group": g, "rank": r})
        for g in range(3)
        for r in (1, 2)
    ),
    *(Target.from_json({"kind": "closest", "scope": "mine", "rank": r}) for r in (1, 2, 3)),
    *(Target.from_json({"kind": "closest", "scope": "parent", "rank": r}) for r in (1, 2)),
]

# Controllers as lists of group sizes: empty groups, groups of one, several.
LAYOUTS = {
    "mixed": [[1, 1, 5], [0, 1, 3], [2, 0, 1]],
    "one-controller": [[1, 1, 12]],
    "group-n-in-one-controller-only": [[1, 0, 4], [1, 0, 0], [1, 3, 0]],
    "many-small": [[1, 1, 2]] * 8,
}


def hierarchy_world(layout: list[list[int]], seed: int, free: int = 3) -> World:
    """A random world whose agents are dealt, in shuffled index order, to the groups of
    `layout`, plus `free` agents outside any controller, with random associations."""
    rng = np.random.default_rng(seed)
    slots = [
        (c, g) for c, groups in enumerate(layout) for g, k in enumerate(groups) for _ in range(k)
    ] + [(-1, -1)] * free
    world = World.scatter([len(slots)], rng, SMALL, markers=MARKERS)
    order = rng.permutation(len(slots))
    world.controller[:] = [slots[k][0] for k in order]
    world.group[:] = [slots[k][1] for k in order]
    kind = rng.integers(0, 3, world.n)  # none, another agent, a fixed point
    world.assoc_valid[:] = kind > 0
    world.assoc_agent[:] = np.where(kind == 1, rng.integers(0, world.n, world.n), -1)
    world.assoc_point[:] = rng.uniform(0, 20, (world.n, 2))
    world.memory[:] = rng.uniform(1, 6, world.n)
    world.obstacles = np.array([[10.0, 10.0, 1.5]])
    return world


def at(
    points: list[tuple[float, float]], headings: list[float] | None = None, **kwargs: object
) -> World:
    kwargs.setdefault("markers", MARKERS)
    return World.from_arrays(points, heading=headings, params=SMALL, **kwargs)  # type: ignore[arg-type]


def point(world: World, idx: list[int], x: float, y: float, heading: float = 0.0) -> Resolved:
    k = len(idx)
    return Resolved(
        np.tile([x, y], (k, 1)).astype(float), np.full(k, heading), np.ones(k, bool), np.full(k, -1)
    )


def agent(world: World, idx: list[int], j: int) -> Resolved:
    k = len(idx)
    return Resolved(
        np.tile(world.pos[j], (k, 1)), np.full(k, world.heading[j]), np.ones(k, bool), np.full(k, j)
    )


def missing(world: World, idx: list[int]) -> Resolved:
    i = np.asarray(idx)
    return Resolved(world.pos[i], world.heading[i], np.zeros(len(i), bool), np.full(len(i), -1))


def feature(name: str, world: World, i: int, *targets: Resolved) -> float:
    return float(FEATURES[name](world, np.array([i]), *targets)[0])


def ref_of(resolved: Resolved, row: int) -> RefTarget:
    return RefTarget(
        float(resolved.pos[row, 0]),
        float(resolved.pos[row, 1]),
        float(resolved.heading[row]),
        bool(resolved.valid[row]),
        int(resolved.index[row]),
    )


# -- catalogue ----------------------------------------------------------------------------


def test_every_catalogue_entry_is_implemented_and_nothing_else() -> None:
    assert prim.unimplemented() == ([], [])
    for spec in BUILTIN_PRIMITIVES:
        table = FEATURES if spec.kind is PrimitiveKind.FEATURE else ACTIONS
        assert spec.name in table, spec.name


# -- vectorised against reference ---------------------------------------------------------


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS.keys())
@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("free", [0, 3], ids=["all-in-hierarchy", "some-free"])
@pytest.mark.parametrize("strategy", ["asked", "declared", "trees-only"])
def test_targets_agree_with_the_reference(
    layout: list[list[int]], seed: int, free: int, strategy: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Declared targets let denser scopes be read off the parent scope's rows; small worlds
    # rank leftovers by brute force unless that is switched off.
    if strategy == "trees-only":
        monkeypatch.setattr(targets, "BRUTE_FORCE_MAX", 0)
        monkeypatch.setattr(targets, "DERIVE_MIN_SHARE", 2.0)
    world = hierarchy_world(layout, seed, free)
    resolver = TargetResolver(world, TARGETS if strategy == "declared" else ())
    rng = np.random.default_rng(seed)
    # Ask first for a small subset, then for everyone, to exercise the lazy fill.
    subset = np.sort(rng.choice(world.n, 3, replace=False))
    for idx in (subset, np.arange(world.n), subset[::-1]):
        for expr in TARGETS:
            got = resolver.resolve(expr, idx)
            for row, i in enumerate(idx):
                want = resolve_ref(world, expr, int(i))
                assert (got.index[row], got.valid[row]) == (want.index, want.valid), (expr, i)
                np.testing.assert_allclose(got.pos[row], (want.x, want.y), atol=1e-12)
                assert got.heading[row] == pytest.approx(want.heading, abs=1e-12)


def _argument_sets(arity: int, rng: np.random.Generator) -> list[tuple[dict, ...]]:
    return [tuple(TARGETS[k] for k in rng.integers(0, len(TARGETS), arity)) for _ in range(12)]


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS.keys())
def test_features_agree_with_the_reference(layout: list[list[int]]) -> None:
    rng = np.random.default_rng(42)
    for seed in range(2):
        world = hierarchy_world(layout, seed, free=3 * seed)
        resolver = TargetResolver(world, TARGETS if seed else ())
        idx = np.arange(world.n)
        for spec in BUILTIN_PRIMITIVES:
            if spec.kind is not PrimitiveKind.FEATURE:
                continue
            for exprs in _argument_sets(spec.arity, rng):
                got = FEATURES[spec.name](world, idx, *(resolver.resolve(e, idx) for e in exprs))
                assert got.dtype == np.float64 and got.shape == (world.n,)
                for i in idx:
                    targets = [resolve_ref(world, e, int(i)) for e in exprs]
                    want = feature_ref(spec.name, world, int(i), *targets)
                    assert got[i] == pytest.approx(want, abs=1e-9), (spec.name, exprs, i)


@pytest.mark.parametrize("layout", LAYOUTS.values(), ids=LAYOUTS.keys())
def test_actions_agree_with_the_reference(layout: list[list[int]]) -> None:
    rng = np.random.default_rng(7)
    for seed in range(2):
        base = hierarchy_world(layout, seed)
        idx = np.arange(base.n)
        for spec in BUILTIN_PRIMITIVES:
            if spec.kind is not PrimitiveKind.ATOMIC:
                continue
            for exprs in _argument_sets(spec.arity, rng)[:6]:
                entered = rng.random(base.n) < 0.5
                vec, ref = copy.deepcopy(base), copy.deepcopy(base)
                resolver = TargetResolver(vec)
                speed, turn = ACTIONS[spec.name](
                    vec, idx, entered, *(resolver.resolve(e, idx) for e in exprs)
                )
                for i in idx:
                    targets = [resolve_ref(ref, e, int(i)) for e in exprs]
                    want = action_ref(spec.name, ref, int(i), bool(entered[i]), *targets)
                    got = (speed[i], turn[i])
                    assert got == pytest.approx(want, abs=1e-9), (spec.name, exprs, i)
                np.testing.assert_allclose(vec.memory, ref.memory, atol=1e-12)
                np.testing.assert_array_equal(vec.assoc_valid, ref.assoc_valid)
                np.testing.assert_array_equal(vec.assoc_agent, ref.assoc_agent)
                np.testing.assert_allclose(vec.assoc_point, ref.assoc_point)


def test_ranks_asked_in_rising_order_are_still_right() -> None:
    world = hierarchy_world(LAYOUTS["mixed"], 3)
    resolver = TargetResolver(world)
    idx = np.arange(world.n)
    for rank in (1, 2, 3):
        got = resolver.resolve(
            Target.from_json({"kind": "closest", "scope": "mine", "rank": rank}), idx
        )
        want = [
            resolve_ref(
                world, Target.from_json({"kind": "closest", "scope": "mine", "rank": rank}), i
            ).index
            for i in idx
        ]
        assert list(got.index) == want


def test_resolver_follows_the_world_tick_and_regrouping() -> None:
    world = hierarchy_world(LAYOUTS["one-controller"], 4, free=0)
    exprs = [
        Target.from_json({"kind": "closest", "scope": "parent", "rank": 1}),
        Target.from_json({"kind": "closest", "scope": "group", "group": 1, "rank": 1}),
        Target.from_json({"kind": "closest", "scope": "mine", "rank": 2}),
    ]
    resolver = TargetResolver(world, exprs)
    idx = np.arange(world.n)
    rng = np.random.default_rng(0)
    for tick in range(6):
        for expr in exprs:
            got = resolver.resolve(expr, idx).index
            assert list(got) == [resolve_ref(world, expr, i).index for i in idx], (tick, expr)
        world.step_motion(np.full(world.n, 0.5), np.full(world.n, 0.2))
        if tick % 2:
            world.group[:] = rng.integers(0, 3, world.n)  # a controller reassigns its groups


def test_malformed_target_expressions_are_library_errors() -> None:
    world = hierarchy_world(LAYOUTS["mixed"], 0)
    resolver = TargetResolver(world)
    for bad in (
        Target.from_json({"kind": "closest", "scope": "cousins"}),
        Target.from_json({"kind": "teleport"}),
        Target.from_json({"kind": "closest", "scope": "group"}),
        Target("marker"),  # a marker without its name
    ):
        with pytest.raises(LibraryError):
            resolver.resolve(bad, np.arange(2))


# -- targets on hand-built hierarchies ----------------------------------------------------


def test_closest_targets_follow_the_hierarchy() -> None:
    #        0 head(c0,g0)  1 tail(c0,g1)  2,3,4 mids(c0,g2)  5 mid of another controller
    world = at(
        [(1, 1), (9, 1), (3, 1), (5, 1), (7, 1), (3.5, 2)],
        controller=[0, 0, 0, 0, 0, 1],
        group=[0, 1, 2, 2, 2, 2],
    )
    r = TargetResolver(world)
    everyone = np.arange(6)

    def idx_of(expr: dict) -> list[int]:
        return list(r.resolve(expr, everyone).index)

    assert idx_of(Target.from_json({"kind": "closest", "scope": "group", "group": 0})) == [
        -1,
        0,
        0,
        0,
        0,
        -1,
    ]
    assert idx_of(Target.from_json({"kind": "closest", "scope": "group", "group": 2})) == [
        2,
        4,
        3,
        2,
        3,
        -1,
    ]
    assert idx_of(
        Target.from_json({"kind": "closest", "scope": "group", "group": 2, "rank": 2})
    ) == [
        3,
        3,
        4,
        4,
        2,
        -1,
    ]
    assert idx_of(Target.from_json({"kind": "closest", "scope": "mine"})) == [-1, -1, 3, 2, 3, -1]
    # Ties in distance go to the lower agent index.
    assert idx_of(Target.from_json({"kind": "closest", "scope": "parent"})) == [2, 4, 0, 2, 1, -1]
    assert idx_of(Target.from_json({"kind": "closest", "scope": "parent", "rank": 2})) == [
        3,
        3,
        3,
        4,
        3,
        -1,
    ]


def test_missing_targets_read_the_querying_agent_itself() -> None:
    world = at([(2, 3), (8, 8)], [0.3, 1.0], controller=[-1, 0], group=[-1, 0])
    r = TargetResolver(world)
    idx = np.arange(2)
    for expr in (
        Target.from_json({"kind": "marker", "name": "Nowhere"}),
        Target.from_json({"kind": "associated"}),
        Target.from_json({"kind": "closest", "scope": "mine"}),
        Target.from_json({"kind": "closest", "scope": "group", "group": 1}),
    ):
        got = r.resolve(expr, idx)
        assert not got.valid.any()
        np.testing.assert_array_equal(got.pos, world.pos)
        np.testing.assert_array_equal(got.heading, world.heading)


def test_marker_targets_face_plus_x() -> None:
    world = at([(2, 3)], [1.0])
    got = TargetResolver(world).resolve(
        Target.from_json({"kind": "marker", "name": "Goal"}), np.array([0])
    )
    assert got.valid[0] and got.index[0] == -1 and got.heading[0] == 0.0
    np.testing.assert_array_equal(got.pos[0], MARKERS["Goal"])


# -- features on hand-built geometry ------------------------------------------------------


def test_distance_and_angle_to() -> None:
    world = at([(5, 5)], [0.0])
    i = [0]
    assert feature("DistanceTo", world, 0, point(world, i, 8, 9)) == pytest.approx(5.0)
    assert feature("AngleTo", world, 0, point(world, i, 5, 8)) == pytest.approx(90.0)
    assert feature("AngleTo", world, 0, point(world, i, 5, 2)) == pytest.approx(-90.0)
    assert feature("AngleTo", world, 0, point(world, i, 1, 5)) == pytest.approx(180.0)
    assert feature("AngleTo", world, 0, point(world, i, 6, 6)) == pytest.approx(45.0)
    assert feature("AngleTo", world, 0, point(world, i, 5, 5)) == 0.0
    turned = at([(5, 5)], [math.pi / 2])
    assert feature("AngleTo", turned, 0, point(turned, i, 9, 5)) == pytest.approx(-90.0)


def test_heading_diff_is_signed_and_wrapped() -> None:
    world = at([(5, 5), (9, 9), (1, 1)], [math.radians(170), math.radians(-170), 0.0])
    assert feature("HeadingDiff", world, 0, agent(world, [0], 1)) == pytest.approx(20.0)
    assert feature("HeadingDiff", world, 1, agent(world, [1], 0)) == pytest.approx(-20.0)
    assert feature("HeadingDiff", world, 2, point(world, [2], 3, 3)) == 0.0


def test_direction_similarity() -> None:
    world = at([(5, 5)])
    i = [0]

    def ds(a: tuple, b: tuple) -> float:
        return feature("DirectionSimilarity", world, 0, point(world, i, *a), point(world, i, *b))

    assert ds((7, 5), (12, 5)) == pytest.approx(1.0)
    assert ds((7, 5), (1, 5)) == pytest.approx(-1.0)
    assert ds((7, 5), (5, 9)) == pytest.approx(0.0, abs=1e-12)
    assert ds((5, 5), (5, 9)) == 0.0


def test_direction_angle_is_direction_similarity_with_its_side() -> None:
    world = at([(5, 5)])
    i = [0]

    def da(a: tuple, b: tuple) -> float:
        return feature("DirectionAngle", world, 0, point(world, i, *a), point(world, i, *b))

    def ds(a: tuple, b: tuple) -> float:
        return feature("DirectionSimilarity", world, 0, point(world, i, *a), point(world, i, *b))

    assert da((7, 5), (5, 9)) == pytest.approx(90.0)  # counter-clockwise positive
    assert da((7, 5), (5, 1)) == pytest.approx(-90.0)  # the mirror: its cosine is the same
    assert ds((7, 5), (5, 9)) == pytest.approx(ds((7, 5), (5, 1)), abs=1e-12)
    assert da((7, 5), (1, 5)) == pytest.approx(180.0)  # never -180
    assert da((7, 5), (1, 5 - 1e-9)) == pytest.approx(-180.0, abs=1e-6)
    assert da((7, 5), (12, 5)) == pytest.approx(0.0, abs=1e-12)
    assert da((5, 5), (5, 9)) == 0.0  # no direction to the agent's own place
    for a, b in [((7, 6), (3, 8)), ((1, 1), (9, 2)), ((6, 9), (2, 2))]:
        assert math.cos(math.radians(da(a, b))) == pytest.approx(ds(a, b))


def test_between() -> None:
    world = at([(5, 5), (5, 9)])
    i = [0]
    a, b = point(world, i, 1, 5), point(world, i, 9, 5)
    assert feature("Between", world, 0, a, b) == pytest.approx(0.0)
    at_a = at([(1, 5)])
    assert feature("Between", at_a, 0, point(at_a, i, 1, 5), point(at_a, i, 9, 5)) == -1.0
    near_b = at([(8, 5)])
    assert feature(
        "Between", near_b, 0, point(near_b, i, 0, 5), point(near_b, i, 10, 5)
    ) == pytest.approx((8 - 2) / 10)
    same = agent(world, i, 1)
    assert feature("Between", world, 0, same, same) == 0.0


def test_distance_between_is_to_the_segment() -> None:
    world = at([(5, 8), (12, 5), (-3, 9)])
    a, b = (0.0, 5.0), (10.0, 5.0)

    def db(i: int) -> float:
        return feature("DistanceBetween", world, i, point(world, [i], *a), point(world, [i], *b))

    assert db(0) == pytest.approx(3.0)
    assert db(1) == pytest.approx(2.0)
    assert db(2) == pytest.approx(5.0)


def test_relative_direction() -> None:
    world = at([(0, 0)])
    i = [0]

    def rd(a: tuple, b: tuple, c: tuple) -> float:
        return feature(
            "RelativeDirection",
            world,
            0,
            point(world, i, *a),
            point(world, i, *b),
            point(world, i, *c),
        )

    assert rd((5, 5), (1, 5), (9, 5)) == pytest.approx(180.0)
    assert rd((0, 0), (1, 0), (0, 1)) == pytest.approx(90.0)  # signed: counter-clockwise +
    assert rd((0, 0), (1, 0), (0, -1)) == pytest.approx(-90.0)
    assert rd((5, 5), (9, 5), (5, 9)) == pytest.approx(90.0)
    assert rd((5, 5), (9, 5), (12, 5)) == pytest.approx(0.0, abs=1e-12)
    assert rd((5, 5), (5, 5), (12, 5)) == 0.0


def test_obstacle_senses_the_nearest_agent_ahead_only() -> None:
    world = at([(5, 5), (7, 5.5), (2.5, 5), (15, 15), (18, 15)], [0.0, 0.0, math.pi, 0.0, 0.0])
    got = FEATURES["Obstacle"](world, np.arange(5))
    # 0 sees 1 ahead; 1, 2 and 4 have their nearest agent behind; 3 sees 4 at sense range.
    assert list(got) == [1.0, 0.0, 0.0, 1.0, 0.0]


def test_speed_is_the_distance_moved_last_tick() -> None:
    """0 before the first tick; then the real displacement: a full step, a turn on the spot
    (0), and an agent pushed back by the one it ran into, in both executors."""
    from hitabc.runtime.reference_primitives import step_motion_ref

    points = [(5, 5), (10, 10), (14, 10), (15.1, 10)]
    headings = [0.0, 0.0, 0.0, math.pi]
    for reference in (False, True):
        world = at(points, headings)
        idx = np.arange(4)
        assert FEATURES["Speed"](world, idx).tolist() == [0.0] * 4
        speeds, turns = [0.5, 0.0, 0.5, 0.0], [0.0, 0.2, 0.0, 0.0]
        if reference:
            step_motion_ref(world, speeds, turns)
            got = [feature_ref("Speed", world, i) for i in range(4)]
        else:
            world.step_motion(np.array(speeds), np.array(turns))
            got = FEATURES["Speed"](world, idx).tolist()
        # Agent 2 moves into agent 3 (1.1 apart, radius 0.5), which holds its ground: the
        # push sends agent 2 back to touching (plus the push margin): it moved 0.09 of 0.5.
        assert got == pytest.approx([0.5, 0.0, world.pos[2, 0] - 14.0, 0.0], abs=1e-12)
        assert 0.08 < got[2] < 0.1, reference


def test_obstacle_senses_circles() -> None:
    world = at([(5, 5), (5, 12)], [0.0, math.pi], obstacles=[[9, 5, 1.5], [5, 16, 1.0]])
    assert list(FEATURES["Obstacle"](world, np.arange(2))) == [1.0, 0.0]


def test_every_feature_reads_zero_for_a_missing_target() -> None:
    world = at([(5, 5), (9, 7)], [0.3, 0.0])
    i = [0]
    present = point(world, i, 2, 9, heading=1.0)
    for spec in BUILTIN_PRIMITIVES:
        if spec.kind is not PrimitiveKind.FEATURE or spec.arity == 0:
            continue
        for hole in range(spec.arity):
            args = [missing(world, i) if k == hole else present for k in range(spec.arity)]
            assert feature(spec.name, world, 0, *args) == 0.0, spec.name


# -- behaviors in closed loop -------------------------------------------------------------


def run(world: World, name: str, expr_list: list[dict], ticks: int, watch: object = None) -> None:
    resolver = TargetResolver(world)
    idx = np.arange(world.n)
    for t in range(ticks):
        targets = [resolver.resolve(e, idx) for e in expr_list]
        speed, turn = ACTIONS[name](world, idx, np.full(world.n, t == 0), *targets)
        world.step_motion(speed, turn)
        if callable(watch):
            watch(world)


def test_move_toward_reaches_a_marker_and_stays() -> None:
    rng = np.random.default_rng(9)
    for _ in range(5):
        start = rng.uniform(1, 19, 2)
        world = at([tuple(start)], [rng.uniform(-math.pi, math.pi)])
        goal = np.array(MARKERS["Goal"])
        bound = int(np.linalg.norm(goal - start) / SMALL.speed) + 15
        run(world, "MoveToward", [Target.from_json({"kind": "marker", "name": "Goal"})], bound)
        assert np.linalg.norm(world.pos[0] - goal) <= SMALL.radius
        parked = world.pos.copy()
        run(world, "MoveToward", [Target.from_json({"kind": "marker", "name": "Goal"})], 10)
        np.testing.assert_array_equal(world.pos, parked)


def test_move_toward_an_agent_stops_beside_it() -> None:
    world = at([(2, 2), (12, 9)], [0.0, 0.0])
    expr = Target.from_json({"kind": "closest", "scope": "parent"})
    world.controller[:] = 0
    world.group[:] = [0, 1]
    gaps = []

    def pin_target(w: World) -> None:
        w.pos[1] = (12, 9)
        w.invalidate()
        gaps.append(math.dist(w.pos[0], w.pos[1]))

    run(world, "MoveToward", [expr], 60, pin_target)
    assert 2 * SMALL.radius <= gaps[-1] <= 3 * SMALL.radius
    assert gaps[-1] == gaps[-10]  # parked, no jitter


def test_move_toward_goes_around_an_agent_in_the_way() -> None:
    world = at([(2, 10), (6, 10)], [0.0, 0.0])
    passed = []
    world.markers["Far"] = (14.0, 10.0)

    def record(w: World) -> None:
        w.pos[1] = (6, 10)  # a parked agent
        w.invalidate()
        passed.append(w.pos[0].copy())

    run(world, "MoveToward", [Target.from_json({"kind": "marker", "name": "Far"})], 60, record)
    assert math.dist(world.pos[0], (14, 10)) <= SMALL.radius
    assert max(abs(p[1] - 10) for p in passed) > 0.3  # it swerved


def test_turn_toward_ends_facing_and_turn_away_ends_facing_away() -> None:
    world = at([(5, 5)], [2.5])
    run(world, "TurnToward", [Target.from_json({"kind": "marker", "name": "Goal"})], 20)
    angle = feature("AngleTo", world, 0, point(world, [0], *MARKERS["Goal"]))
    assert angle == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_array_equal(world.pos[0], (5, 5))
    run(world, "TurnAway", [Target.from_json({"kind": "marker", "name": "Goal"})], 20)
    angle = feature("AngleTo", world, 0, point(world, [0], *MARKERS["Goal"]))
    assert abs(angle) == pytest.approx(180.0, abs=1e-9)


def test_align_with_takes_the_target_heading() -> None:
    world = at([(5, 5), (9, 9)], [-2.0, 1.2])
    world.controller[:] = 0
    world.group[:] = 0
    resolver = TargetResolver(world)
    for _ in range(20):
        x = resolver.resolve(Target.from_json({"kind": "closest", "scope": "mine"}), np.array([0]))
        speed, turn = ACTIONS["AlignWith"](world, np.array([0]), np.array([False]), x)
        world.step_motion(np.append(speed, 0), np.append(turn, 0))
    assert world.heading[0] == pytest.approx(1.2)


@pytest.mark.parametrize("name, sense", [("Orbit", -1.0), ("OrbitNeg", 1.0)])
def test_orbit_holds_its_radius_for_a_full_circle(name: str, sense: float) -> None:
    centre = np.array([10.0, 10.0])
    world = at([(15, 10)], [sense * math.pi / 2], markers={"C": (10.0, 10.0)})
    swept, last = [0.0], [0.0]
    radii = []

    def track(w: World) -> None:
        v = w.pos[0] - centre
        a = math.atan2(v[1], v[0])
        swept[0] += math.remainder(a - last[0], 2 * math.pi)
        last[0] = a
        radii.append(float(np.linalg.norm(v)))

    steps = []

    def track_steps(w: World) -> None:
        before = swept[0]
        track(w)
        steps.append(abs(swept[0] - before))

    # At radius 5 the orbit_step (2 degrees a tick) is slower than full speed (5.7 degrees).
    run(world, name, [Target.from_json({"kind": "marker", "name": "C"})], 190, track_steps)
    assert world.memory[0] == pytest.approx(5.0)
    assert sense * swept[0] > 2 * math.pi
    assert max(abs(r - 5.0) for r in radii) < 0.02
    assert max(steps[5:]) <= world.params.orbit_step * 1.02


def test_orbit_goes_at_full_speed_far_from_its_centre() -> None:
    big = dataclasses.replace(SMALL, width=100.0, height=100.0)
    world = World.from_arrays(
        [(70.0, 50.0)], heading=[math.pi / 2], params=big, markers={"C": (50.0, 50.0)}
    )  # radius 20 > 0.5 / orbit_step
    moved = []

    def track(w: World) -> None:
        moved.append(w.pos[0].copy())

    run(world, "OrbitNeg", [Target.from_json({"kind": "marker", "name": "C"})], 20, track)
    assert world.memory[0] == pytest.approx(20.0)
    step = [float(np.linalg.norm(b - a)) for a, b in zip(moved, moved[1:], strict=False)]
    assert min(step[2:]) == pytest.approx(world.params.speed, abs=1e-6)


def test_orbit_entered_facing_the_wrong_way_settles_onto_its_radius() -> None:
    world = at([(15, 10)], [math.pi], markers={"C": (10.0, 10.0)})
    radii = []
    run(
        world,
        "Orbit",
        [Target.from_json({"kind": "marker", "name": "C"})],
        60,
        lambda w: radii.append(math.dist(w.pos[0], (10, 10))),
    )
    assert min(radii) > 4.5
    assert max(abs(r - 5.0) for r in radii[30:]) < 0.01


def test_associate_remembers_agents_by_index_and_points_by_position() -> None:
    world = at([(2, 2), (6, 2), (2, 9)], controller=[0, 0, 0], group=[0, 1, 1])
    resolver = TargetResolver(world)
    idx = np.array([0, 2])
    x = resolver.resolve(Target.from_json({"kind": "closest", "scope": "group", "group": 1}), idx)
    assert list(x.index) == [1, 1]
    speed, turn = ACTIONS["Associate"](world, idx, np.ones(2, bool), x)
    assert not speed.any() and not turn.any()
    assert list(world.assoc_agent[idx]) == [1, 1] and world.assoc_valid[idx].all()
    ACTIONS["Associate"](
        world,
        np.array([1]),
        np.ones(1, bool),
        resolver.resolve(Target.from_json({"kind": "marker", "name": "Goal"}), np.array([1])),
    )
    world.pos[1] = (7, 3)  # the associated agent moves; the association follows it
    world.invalidate()
    got = resolver.resolve(Target.from_json({"kind": "associated"}), np.arange(3))
    np.testing.assert_array_equal(got.pos, [(7, 3), MARKERS["Goal"], (7, 3)])
    assert list(got.index) == [1, -1, 1]
    ACTIONS["Associate"](
        world,
        np.array([0]),
        np.ones(1, bool),
        resolver.resolve(Target.from_json({"kind": "marker", "name": "Nowhere"}), np.array([0])),
    )
    assert not world.assoc_valid[0]


def test_actions_with_a_missing_target_stop() -> None:
    world = at([(5, 5)], [0.4])
    for spec in BUILTIN_PRIMITIVES:
        if spec.kind is PrimitiveKind.ATOMIC and spec.arity and spec.name != "Associate":
            args = [missing(world, [0])] * spec.arity
            speed, turn = ACTIONS[spec.name](world, np.array([0]), np.array([True]), *args)
            assert (speed[0], turn[0]) == (0.0, 0.0), spec.name


def test_move_to_line_and_midpoint_arrive() -> None:
    line = [
        Target.from_json({"kind": "marker", "name": "HomeBase"}),
        Target.from_json({"kind": "marker", "name": "Goal"}),
    ]
    world = at([(16, 16)], [0.0])
    run(world, "MoveToLine", line, 60)
    assert (
        feature(
            "DistanceBetween",
            world,
            0,
            point(world, [0], *MARKERS["HomeBase"]),
            point(world, [0], *MARKERS["Goal"]),
        )
        <= SMALL.radius
    )
    world = at([(2, 2)], [2.0])
    run(world, "MoveToMidpoint", line, 60)
    assert math.dist(world.pos[0], (9.5, 10.5)) <= SMALL.radius


def test_move_to_line_keeps_the_place_it_chose_on_entry() -> None:
    """MoveToLine(X, Y) aims at the agent's distance from Y along the line, remembered on
    entry and mirrored when the agent starts beyond Y: the place stays put when X moves."""
    world = at([(12, 14), (4, 4), (10, 4), (6, 6)], [0.0, 0.0, 0.0, 0.0])
    # agent 1 is X (the far end), agent 2 is Y; the line runs along y = 4.
    x, y = agent(world, [0, 3], 1), agent(world, [0, 3], 2)
    ACTIONS["MoveToLine"](world, np.array([0, 3]), np.array([True, True]), x, y)
    # agent 0 projects 2 beyond Y (x = 12): mirrored, 2 from Y; agent 3 projects 4 from Y.
    assert world.memory[[0, 3]] == pytest.approx([2.0, 4.0])
    goal, _ = geometry.line_goal(world.memory[[0, 3]], x.pos, y.pos, SMALL.line_clearance)
    np.testing.assert_allclose(goal, [[8.0, 4.0], [6.0, 4.0]])
    # X moving away does not move the place: it is a distance from Y.
    far = Resolved(np.tile([1.0, 4.0], (2, 1)), np.zeros(2), np.ones(2, bool), np.full(2, 1))
    goal, _ = geometry.line_goal(world.memory[[0, 3]], far.pos, y.pos, SMALL.line_clearance)
    np.testing.assert_allclose(goal, [[8.0, 4.0], [6.0, 4.0]])
    # Farther than the segment is long, the place is clamped clear of X.
    goal, _ = geometry.line_goal(np.array([30.0]), x.pos[:1], y.pos[:1], SMALL.line_clearance)
    np.testing.assert_allclose(goal, [[5.0, 4.0]])


def test_move_to_midpoint_on_a_line_lands_on_the_line_between_its_neighbours() -> None:
    # Neighbours at (6, 5) and (9, 7); the line is y = 5 from x = 2 to x = 18.
    world = at([(7, 9), (6, 5), (9, 7)], [-math.pi / 2, 0.0, 0.0])
    a, b = point(world, [0], 2.0, 5.0), point(world, [0], 18.0, 5.0)
    x, y = agent(world, [0], 1), agent(world, [0], 2)
    for _ in range(40):
        speed, turn = ACTIONS["MoveToMidpointOn"](
            world, np.array([0]), np.array([False]), x, y, a, b
        )
        world.step_motion(np.array([speed[0], 0.0, 0.0]), np.array([turn[0], 0.0, 0.0]))
        x, y = agent(world, [0], 1), agent(world, [0], 2)
    # The midpoint (7.5, 6) brought onto the line: (7.5, 5), to within the fine tolerance.
    assert math.dist(world.pos[0], (7.5, 5.0)) <= SMALL.midpoint_tolerance + 1e-9


def test_a_midpoint_just_behind_is_reached_by_backing_up() -> None:
    world = at([(10, 10), (8.0, 10), (11.2, 10)], [0.0, 0.0, 0.0])
    x, y = agent(world, [0], 1), agent(world, [0], 2)
    speed, turn = ACTIONS["MoveToMidpoint"](world, np.array([0]), np.array([False]), x, y)
    # The midpoint (9.6, 10) is 0.4 behind: back up 0.4 without turning.
    assert (speed[0], turn[0]) == (pytest.approx(-0.4), 0.0)


@pytest.mark.parametrize("offset", [(0.0, 0.5), (-0.2, 0.5), (-1e-15, 0.6)])
def test_a_midpoint_abeam_is_turned_to_not_backed_toward(offset: tuple[float, float]) -> None:
    # Backing straight never closes a sideways offset: a point outside the rear cone (the
    # facing tolerance) is turned toward. It once froze a Mid whose point was exactly abeam
    # (backing 1e-15 a tick, never turning): echelon left, 5 Mids, seed 6.
    dx, dy = offset
    gx, gy = 10.0 + dx, 10.0 + dy
    world = at([(10, 10), (gx - 1.5, gy), (gx + 1.5, gy)], [0.0, 0.0, 0.0])
    x, y = agent(world, [0], 1), agent(world, [0], 2)
    speed, turn = ACTIONS["MoveToMidpoint"](world, np.array([0]), np.array([False]), x, y)
    assert turn[0] > 0.0 and speed[0] >= 0.0
    refs = [RefTarget(*world.pos[j], float(world.heading[j]), True, j) for j in (1, 2)]
    assert action_ref("MoveToMidpoint", world, 0, False, *refs) == pytest.approx(
        (speed[0], turn[0])
    )
    for _ in range(200):  # and it gets there
        speed, turn = ACTIONS["MoveToMidpoint"](world, np.array([0]), np.array([False]), x, y)
        world.step_motion(np.array([speed[0], 0.0, 0.0]), np.array([turn[0], 0.0, 0.0]))
        x, y = agent(world, [0], 1), agent(world, [0], 2)
    assert math.dist(world.pos[0], (gx, gy)) <= SMALL.midpoint_tolerance + 1e-9


@pytest.mark.parametrize("name", ["Approach", "Retreat"])
def test_straight_motions_back_up_rather_than_turn_round(name: str) -> None:
    """Approach and Retreat move along the line to X with whichever end faces it: an agent
    facing the wrong way backs up, and no tick moves it off the line."""
    target = Target.from_json({"kind": "marker", "name": "HomeBase"})  # (4, 16)
    for heading in (0.0, 1.0, 2.0, 3.0, -2.5):
        world = at([(10.0, 10.0)], [heading])
        on_line: list[float] = []

        def watch(w: World, seen: list[float] = on_line) -> None:
            rel = w.pos[0] - np.array([4.0, 16.0])
            seen.append(abs(rel[0] + rel[1]))  # distance from the line x + y = 20, x sqrt 2

        run(world, name, [target], 12, watch)
        assert max(on_line) <= 1e-9, (name, heading)
        moved = math.dist(world.pos[0], (10.0, 10.0))
        assert moved > 2.0, (name, heading)
        closer = math.dist(world.pos[0], (4, 16)) < math.dist((10, 10), (4, 16))
        assert closer == (name == "Approach"), (name, heading)


def test_simple_motions() -> None:
    world = at([(5, 5)], [0.0])
    idx, e = np.array([0]), np.array([False])
    p = SMALL
    assert ACTIONS["Forward"](world, idx, e) == (pytest.approx([p.speed]), pytest.approx([0]))
    assert ACTIONS["Backward"](world, idx, e)[0][0] == -p.speed / 2
    assert ACTIONS["RotateLeft"](world, idx, e)[1][0] == p.turn_rate
    assert ACTIONS["RotateRight"](world, idx, e)[1][0] == -p.turn_rate
    assert not np.any(ACTIONS["Stop"](world, idx, e))


# -- user primitives ----------------------------------------------------------------------


def test_register_feature_and_action() -> None:
    def speed_of_light(world: World, idx: np.ndarray) -> np.ndarray:
        return np.full(len(idx), 3e8)

    spec = prim.register_feature("LightSpeed", (), speed_of_light, "c", "m/s")
    try:
        assert spec.kind is PrimitiveKind.FEATURE and spec.units == "m/s"
        assert FEATURES["LightSpeed"] is speed_of_light
        assert prim.catalog_with_user_primitives().get("LightSpeed") == spec
        assert prim.unimplemented() == ([], [])
        with pytest.raises(RunError, match="already defined"):
            prim.register_action("LightSpeed", (), speed_of_light)
        with pytest.raises(RunError, match="already defined"):
            prim.register_feature("DistanceTo", ("X",), speed_of_light)
    finally:
        prim.unregister("LightSpeed")
    assert "LightSpeed" not in FEATURES


def test_load_user_module_returns_what_it_registered(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "my_prims_for_test.py").write_text(
        textwrap.dedent("""
        import numpy as np
        from hitabc.runtime.primitives import register_action, register_feature

        def wobble(world, idx, entered, x):
            return np.zeros(len(idx)), np.full(len(idx), 0.1)

        def height(world, idx):
            return world.pos[idx, 1].copy()

        register_action("Wobble", ("X",), wobble, "Turn a little.")
        register_feature("Height", (), height, "The agent's y.", "world units")
    """)
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        specs = prim.load_user_module("my_prims_for_test")
        assert [(s.name, s.kind, s.params) for s in specs] == [
            ("Wobble", PrimitiveKind.ATOMIC, ("X",)),
            ("Height", PrimitiveKind.FEATURE, ()),
        ]
        catalog = Catalog.builtin()
        for s in specs:
            catalog.add(s)
        assert catalog.get("Wobble") is not None
        world = at([(5, 7)])
        assert feature("Height", world, 0) == 7.0
        assert [s.name for s in prim.load_user_module("my_prims_for_test")] == ["Wobble", "Height"]
    finally:
        for name in ("Wobble", "Height"):
            prim.unregister(name)
        sys.modules.pop("my_prims_for_test", None)


def test_load_user_module_wraps_import_failures() -> None:
    with pytest.raises(RunError, match="no_such_primitives_module"):
        prim.load_user_module("no_such_primitives_module")


def test_the_documented_user_module_works(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    doc = (Path(__file__).parent.parent / "docs" / "primitives.md").read_text()
    code = doc.split("```python\n# my_primitives.py\n", 1)[1].split("```", 1)[0]
    (tmp_path / "doc_example_primitives.py").write_text(code)
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        specs = prim.load_user_module("doc_example_primitives")
        assert [s.name for s in specs] == ["DistanceToWall", "Creep"]
        world = at([(3, 12)], [0.0])
        assert feature("DistanceToWall", world, 0) == 3.0
        x = point(world, [0], 3, 19)
        speed, turn = ACTIONS["Creep"](world, np.array([0]), np.array([True]), x)
        assert (speed[0], turn[0]) == (SMALL.speed / 2, pytest.approx(SMALL.turn_rate))
    finally:
        for name in ("DistanceToWall", "Creep"):
            prim.unregister(name)
        sys.modules.pop("doc_example_primitives", None)
