"""Compiled kernels against the numpy code they stand for (docs/execution.md, "Compiled
kernels"): the same answers on many random inputs, edge cases included. The collision
resolver's (runtime/contact_kernels.py) against runtime/contacts.py's numpy steps, on many
random worlds: dense crowds that need several rounds of putting agents back, coincident
agents, 0 to 2 agents, batched episodes, standing agents holding their ground or not,
obstacles and boxes, toroidal fields, 0 to 3 relaxation passes."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from hitabc.runtime import contact_kernels as kernels
from hitabc.runtime import contacts
from hitabc.runtime.ranking import rank_closest, rank_numpy
from hitabc.runtime.spatial import TIE_DECIMALS, tie_key
from hitabc.runtime.world import World, WorldParams


def test_the_kernels_rounding_is_tie_key() -> None:
    rng = np.random.default_rng(0)
    for scale in (1e-6, 1.0, 30.0, 1e4):
        d = np.abs(rng.normal(size=500_000)) * scale
        # Distances a hair from a rounding boundary, where a different rounding would show.
        d[:1000] = np.round(d[:1000], TIE_DECIMALS) + 0.5 * 10.0**-TIE_DECIMALS
        ours = np.rint(d * 10.0**TIE_DECIMALS) / 10.0**TIE_DECIMALS
        assert np.array_equal(ours, tie_key(d))


def _scope(rng: np.random.Generator, n: int, keys: int) -> tuple[np.ndarray, ...]:
    key = rng.integers(-1, keys, size=n)
    cand = np.flatnonzero((key >= 0) & (rng.random(n) < 0.8))
    sorted_cand = cand[np.argsort(key[cand], kind="stable")]
    return key, key[sorted_cand], sorted_cand


@pytest.mark.parametrize("torus", [False, True])
def test_rank_closest_equals_the_numpy_ranking(torus: bool) -> None:
    rng = np.random.default_rng(1 + torus)
    size = (40.0, 25.0) if torus else None
    for trial in range(300):
        n = int(rng.integers(0, 60))
        key, sorted_key, sorted_cand = _scope(rng, n, int(rng.integers(1, 5)))
        if trial % 3 == 0:  # on a coarse grid: many exactly equal distances (ties)
            pos = rng.integers(0, 8, size=(n, 2)).astype(np.float64)
        else:
            pos = rng.uniform(0.0, 40.0, size=(n, 2))
        if n > 3 and trial % 5 == 0:
            pos[1] = pos[0]  # two agents on one spot
        q = rng.permutation(n)[: int(rng.integers(0, n + 1))]
        ranks = int(rng.integers(1, 5))
        got = rank_closest(q, key, sorted_key, sorted_cand, pos, ranks, size)
        want = rank_numpy(q, key, sorted_key, sorted_cand, pos, ranks, size)
        assert np.array_equal(got, want), (trial, n, ranks)


def test_rank_closest_of_nobody() -> None:
    empty = np.zeros(0, dtype=np.int64)
    got = rank_closest(empty, empty, empty, empty, np.zeros((0, 2)), 2)
    assert got.shape == (0, 2)
    one = np.array([0])
    assert rank_closest(one, one * 0, one * 0, one, np.zeros((1, 2)), 1).tolist() == [[-1]]


# -- the collision resolver --------------------------------------------------------


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def crowd(rng: np.random.Generator, n: int, side: float) -> np.ndarray:
    """n points in a square of `side`: random, with a few on a lattice of exactly the
    contact distance and a few on top of others."""
    pts = rng.uniform(0.0, side, (n, 2))
    if n >= 8:
        k = n // 8
        pts[:k] = np.stack((np.arange(k) % 4, np.arange(k) // 4), -1) + 1.0
        pts[k : 2 * k] = pts[rng.integers(0, n, k)]
    return pts


def random_world(seed: int) -> tuple[World, np.ndarray]:
    """A world just moved (its agents where they were at the start of the tick: `before`),
    with random rules; crowded enough that many pairs touch."""
    rng = np.random.default_rng(seed)
    n = int(rng.choice([2, 3, 5, 12, 40, 100, 300, 1000]))
    side = math.sqrt(n) * float(rng.uniform(0.6, 1.6)) + 1.0
    params = WorldParams(
        width=side + 2.0,
        height=side + float(rng.uniform(1.0, 4.0)),
        hold_ground=bool(rng.integers(2)),
        collision_passes=int(rng.integers(0, 4)),
        toroidal=bool(rng.integers(4) == 0),
        radius=float(rng.choice([0.5, 0.5, 0.3, 0.71])),
    )
    before = crowd(rng, n, side)
    moving = rng.uniform(size=n) < 0.7
    step = rng.uniform(-1.0, 1.0, (n, 2)) * 0.5
    pos = before + np.where(moving[:, None], step, 0.0)
    obstacles = None
    if rng.integers(3) == 0:
        obstacles = np.column_stack((rng.uniform(0, side, (3, 2)), rng.uniform(0.3, 2.0, 3)))
    world = World.from_arrays(pos, params=params, obstacles=obstacles)
    if rng.integers(3) == 0:
        x0, y0 = rng.uniform(0, side, 2)
        world.boxes = np.array([[x0, y0, x0 + 1.5, y0 + 0.7]])
    if rng.integers(3) == 0 and n >= 5:
        world.episode = np.sort(rng.integers(0, 4, n)).astype(np.int64)
        hi = np.array([params.width, params.height]) - params.radius
        world.field_hi = np.repeat(hi[None, :], n, axis=0) - world.episode[:, None] * 0.5
    world._moving = moving
    return world, before


def resolved(world: World, before: np.ndarray, numpy: bool) -> np.ndarray:
    w = copy.deepcopy(world)
    (contacts.resolve_collisions_numpy if numpy else contacts.resolve_collisions)(w, before)
    return w.pos


@pytest.mark.parametrize("chunk", range(8))
def test_resolve_collisions_is_the_numpy_resolver(chunk: int) -> None:
    """The compiled resolver moves every agent exactly as the numpy one, over 400 random
    worlds; among them, worlds where agents were put back."""
    put_back = 0
    for seed in range(chunk * 50, chunk * 50 + 50):
        world, before = random_world(seed)
        got, want = resolved(world, before, False), resolved(world, before, True)
        assert same_bits(got, want), seed
        moved = np.any(world.pos != before, axis=1)
        put_back += int(np.sum(moved & np.all(got == before, axis=1)))
    assert put_back > 0


def test_resolve_collisions_of_few_agents() -> None:
    """0, 1 and 2 agents (touching, coincident, apart) as the numpy resolver has them."""
    for pts in ([], [[3.0, 3.0]], [[3.0, 3.0], [3.5, 3.2]], [[3.0, 3.0], [3.0, 3.0]]):
        for moving in ([True, True], [True, False], [False, False]):
            world = World.from_arrays(np.array(pts, dtype=np.float64).reshape(-1, 2))
            world._moving = np.array(moving[: world.n], dtype=bool)
            before = world.pos - 0.25
            assert same_bits(resolved(world, before, False), resolved(world, before, True))


def sorted_kd_pairs(pos: np.ndarray, reach: float, episode: np.ndarray | None) -> np.ndarray:
    lifted = pos if episode is None else np.column_stack((pos, episode * 1e6))
    pairs = contacts._sorted_pairs(contacts._contact_search(lifted, reach), len(pos))
    return np.asarray(pairs, dtype=np.int64).reshape(-1, 2)


@pytest.mark.parametrize("n", [0, 1, 2, 7, 50, 400, 3000, 30000])
def test_first_search_by_cells_is_the_kd_tree_search(n: int) -> None:
    """The cells' first contact search gives the k-d tree's pairs in the same order, for
    crowds with pairs at exactly the contact distance and coincident agents, one episode or
    several."""
    rng = np.random.default_rng(n)
    for reach in (1.0, 0.6, 1.42):
        pos = crowd(rng, n, math.sqrt(n) + 1.0)
        episode = np.sort(rng.integers(0, 3, n)).astype(np.int64)
        for ep in (None, episode):
            got = contacts.contact_search(pos, reach, ep)
            assert same_bits(got, sorted_kd_pairs(pos, reach, ep))


@pytest.mark.parametrize("seed", range(6))
def test_pairs_touching_are_the_cells_pairs(seed: int) -> None:
    """The kernel's touching pairs of some agents are exactly _ContactCells', also for agents
    asked at other positions than the cells have (as the rounds of putting back ask)."""
    rng = np.random.default_rng(seed)
    n = int(rng.choice([3, 60, 500, 2000]))
    pts = crowd(rng, n, math.sqrt(n))
    episode = None if seed % 2 else np.sort(rng.integers(0, 3, n)).astype(np.int64)
    reach = 1.0
    cells = contacts._ContactCells(pts, reach, episode)
    ep = contacts._episodes(episode)
    order, keys, stride, shift = kernels.build_cells(
        pts, 1.0 / (reach * contacts.CELL_WIDENING), ep
    )
    assert same_bits(order[np.argsort(order)], np.arange(n)) and same_bits(keys, cells.keys)
    assert (stride, shift) == (cells.stride, cells.shift)
    asked = np.sort(rng.choice(n, max(1, n // 5), replace=False))
    moved = pts.copy()
    moved[asked[::2]] += rng.uniform(-2.0, 2.0, (len(asked[::2]), 2))
    inv = 1.0 / (reach * contacts.CELL_WIDENING)
    for pos in (pts, moved, pts[:0] if n == 0 else pts):
        got = kernels.touching_pairs(pos, asked, order, keys, stride, shift, inv, 1.0, ep, False)
        want = cells.pairs_touching(pos, asked)
        assert same_bits(got, np.asarray(want, dtype=np.int64).reshape(-1, 2))
    empty = np.zeros(0, dtype=np.int64)
    got = kernels.touching_pairs(pts, empty, order, keys, stride, shift, inv, 1.0, ep, False)
    assert got.shape == (0, 2)


@pytest.mark.parametrize("hold_ground", [True, False])
def test_separate_is_separate_pairs(hold_ground: bool) -> None:
    """The kernel's pushes are separate_pairs' to the bit: many pairs of one agent (summed
    in pair order), coincident agents (numpy's cos and sin), movers and standing agents."""
    rng = np.random.default_rng(3)
    for trial in range(60):
        n = int(rng.integers(2, 300))
        pos = crowd(rng, n, math.sqrt(n) * 0.8)
        pairs = sorted_kd_pairs(pos, 1.0, None)
        if trial % 5 == 0:
            pairs = pairs[:0]
        world = World.from_arrays(pos, params=WorldParams(hold_ground=hold_ground))
        world._moving = rng.uniform(size=n) < 0.6
        ref = copy.deepcopy(world)
        contacts._separate(world, pairs)
        contacts.separate_pairs(ref, pairs)
        assert same_bits(world.pos, ref.pos), trial


def test_kernels_leave_the_gil() -> None:
    """The contact kernels are compiled without the GIL, as every kernel is (a helper
    thread may run one while the main thread works)."""
    for k in (kernels.all_touching_pairs, kernels.settle_kernel, kernels.separate_kernel):
        assert k.compile().targetoptions.get("nogil") is True


# -- steering ---------------------------------------------------------------------------


def steering_world(seed: int) -> tuple[World, np.ndarray, np.ndarray, np.ndarray]:
    """A crowd with headings wrapped or not, and for a random subset of its agents a
    desired direction (some far outside (-pi, pi], some exactly pi round), a goal distance
    and the agents to ignore."""
    from hitabc.runtime.steering_kernels import wrap_one  # noqa: F401 (compiled with the rest)

    rng = np.random.default_rng(seed)
    n = int(rng.choice([48, 60, 100, 300]))
    pts = crowd(rng, n, math.sqrt(n) * float(rng.uniform(0.5, 3.0)) + 1.0)
    world = World.from_arrays(pts, params=WorldParams(width=200.0, height=200.0))
    world.heading = rng.uniform(-1.0, 1.0, n) * float(rng.choice([math.pi, 3 * math.pi, 40.0]))
    if seed % 4 == 0:
        world.heading[: n // 4] = np.round(world.heading[: n // 4])
    idx = np.sort(rng.permutation(n)[: int(rng.integers(1, n + 1))]).astype(np.int64)
    k = len(idx)
    desired = rng.uniform(-1.0, 1.0, k) * float(rng.choice([math.pi, 5 * math.pi, 100.0]))
    desired[: k // 5] = world.heading[idx[: k // 5]] + math.pi * rng.choice([-1.0, 1.0])
    goal_dist = np.where(rng.random(k) < 0.3, np.inf, rng.uniform(0.0, 6.0, k))
    return world, idx, desired, goal_dist


def test_steering_kernels_are_the_numpy_steering(monkeypatch) -> None:
    """avoid_ahead and steer in their compiled forms give the numpy forms' bits on crowds
    with coincident and touching agents, wrapped and unwrapped angles, agents to ignore,
    scalar and per-agent goal distances and speeds."""
    from hitabc.runtime import steering
    from hitabc.runtime.steering_kernels import libm_agrees

    if not libm_agrees():
        pytest.skip("the compiled trigonometry is not numpy's here: steering keeps numpy")
    deflected = moved = stood = 0
    for seed in range(60):
        world, idx, desired, goal_dist = steering_world(seed)
        rng = np.random.default_rng(100 + seed)
        nn, _ = world.nearest_neighbour()
        ignore = [np.where(rng.random(len(idx)) < 0.5, nn[idx], -1) for _ in range(seed % 3)]
        speed = rng.uniform(0.0, 1.0, len(idx)) if seed % 2 else 0.7
        got = []
        for compiled in (True, False):
            monkeypatch.setattr(steering, "_compiled", lambda w, c=compiled: c)
            avoided = steering.avoid_ahead(world, idx, desired, goal_dist, ignore)
            far = steering.avoid_ahead(world, idx, desired, np.inf)
            got.append((avoided, far, *steering.steer(world, idx, avoided, speed)))
        for a, b in zip(*got, strict=True):
            assert same_bits(a, b), seed
        deflected += int(np.count_nonzero(got[1][1] != desired))
        moved += int(np.count_nonzero(got[1][2] > 0.0))
        stood += int(np.count_nonzero(got[1][2] == 0.0))
    # The cases that matter happened: deflections and slides, moving and turning in place.
    assert deflected > 100 and moved > 100 and stood > 100


def test_wrap_one_is_wrap_angle() -> None:
    from hitabc.runtime.steering_kernels import wrap_one
    from hitabc.runtime.world import wrap_angle

    rng = np.random.default_rng(7)
    values = [0.0, -0.0, math.pi, -math.pi, 3 * math.pi, -3 * math.pi, 1e300, -1e300]
    values += [math.inf, -math.inf, math.nan, np.nextafter(math.pi, 0.0), 5 * math.pi]
    a = np.concatenate([values, rng.normal(0, 10, 3000), rng.uniform(-13, 13, 3000)])
    with np.errstate(invalid="ignore"):  # inf has no remainder: NaN, in both
        want = wrap_angle(a)
    got = np.array([wrap_one(float(v)) for v in a])
    assert same_bits(got, want)


def test_steering_keeps_numpy_where_the_compiled_trigonometry_differs(monkeypatch) -> None:
    from hitabc.runtime import steering, steering_kernels

    world = steering_world(0)[0]
    assert steering._compiled(world) == steering_kernels.libm_agrees()
    monkeypatch.setattr(steering_kernels, "_agrees", False)
    assert not steering._compiled(world)


# -- decision trees ---------------------------------------------------------------------


def _random_tree(rng: np.random.Generator, n_inputs: int, n_classes: int):
    """A tree of up to about 60 nodes, children numbered after their parents."""
    from hitabc.library.nodes import TreeArrays

    left, right, feature, threshold, cls = [-1], [-1], [-2], [-2.0], [0]
    frontier = [0]
    while frontier and len(left) < 60:
        node = frontier.pop(0)
        if rng.random() < 0.25 and node:
            cls[node] = int(rng.integers(n_classes))
            continue
        left[node], right[node] = len(left), len(left) + 1
        feature[node] = int(rng.integers(n_inputs))
        threshold[node] = float(np.float32(rng.normal()))  # thresholds on float32 values
        if rng.random() < 0.3:
            threshold[node] = float(rng.normal())
        for _ in range(2):
            left.append(-1), right.append(-1), feature.append(-2)
            threshold.append(-2.0), cls.append(int(rng.integers(n_classes)))
            frontier.append(len(left) - 1)
    return TreeArrays(tuple(left), tuple(right), tuple(feature), tuple(threshold), tuple(cls))


def test_the_compiled_tree_walk_is_the_numpy_walk() -> None:
    """A tree predicts the same classes for 48 rows or more (the compiled walk) as for the
    same rows a few at a time (the Python and numpy walks), inputs on the thresholds
    included."""
    from hitabc.library.model import Slot
    from hitabc.runtime.learned import _tree_predictor

    rng = np.random.default_rng(8)
    inputs = [{"feature": f, "transform": "identity"} for f in range(3)]
    slot = Slot.from_json(
        {"source": "trained", "learner": "constant", "classes": ["A", "B", "C"], "inputs": inputs}
    )
    for _ in range(40):
        tree = _random_tree(rng, 3, 3)
        predict = _tree_predictor(tree, list(slot.inputs), 3)
        X = rng.normal(size=(int(rng.integers(48, 300)), 3))
        X[: len(X) // 4, 0] = np.array(tree.threshold)[
            rng.integers(0, len(tree.threshold), len(X) // 4)
        ]
        X[:3, 1] = np.nan
        whole = predict(X)
        parts = np.concatenate([predict(X[i : i + 20]) for i in range(0, len(X), 20)])
        assert same_bits(whole, parts)
