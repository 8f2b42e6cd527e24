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
    """The first contact search can run on the helper thread while the main thread works
    (World.prepare_motion): its kernel is compiled without the GIL."""
    for k in (kernels.all_touching_pairs, kernels.settle_kernel, kernels.separate_kernel):
        assert k.compile().targetoptions.get("nogil") is True
