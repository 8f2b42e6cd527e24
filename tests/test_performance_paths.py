"""Fast paths of the vectorised runtime give bit-for-bit the answers of the plain code they
replace: wrap_angle without np.mod, the nonzero test without np.hypot, the remembered
vector lengths, the shared neighbour query (pykdtree) asked in a spatial order with a
cut-off and in chunks shared with a helper thread, the contact search with and without its tree rebuilt, the
grid query, and the formation tests (criterion by criterion, many formations at once)."""

from __future__ import annotations

import sys
import warnings

import numpy as np
import pytest
from scipy.spatial import cKDTree

from hitabc.runtime import contacts as contacts_module
from hitabc.runtime import geometry
from hitabc.runtime import spatial as spatial_module
from hitabc.runtime import world as world_module
from hitabc.runtime.world import PointIndex, World, nearest_by_index, take_rows, wrap_angle


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    a, b = np.asarray(a), np.asarray(b)
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


def edge_angles() -> np.ndarray:
    """Random angles and every float within 40 steps of the values where wrapping changes."""
    rng = np.random.default_rng(7)
    values = [
        rng.uniform(-15.0, 15.0, 200_000),
        rng.uniform(-1e-15, 1e-15, 1000),
        rng.uniform(-1e6, 1e6, 1000),
    ]
    for c in (0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi, 3 * np.pi, 4 * np.pi, -3 * np.pi):
        for direction in (np.inf, -np.inf):
            x, run = c, []
            for _ in range(40):
                run.append(x)
                x = np.nextafter(x, direction)
            values.append(np.array(run))
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e-300, 1e308, -1e308]
    values.append(np.array(special))
    a = np.concatenate(values)
    return np.concatenate([a, np.pi - a])


def test_wrap_angle_matches_np_mod_bit_for_bit() -> None:
    a = edge_angles()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert same_bits(wrap_angle(a), np.pi - np.mod(np.pi - a, 2.0 * np.pi))
        assert same_bits(world_module._mod_two_pi(a), np.mod(a, 2.0 * np.pi))


def test_nonzero_is_norm_greater_than_zero() -> None:
    vals = np.array([0.0, -0.0, 1.0, -2.5, np.inf, -np.inf, np.nan, 5e-324, -5e-324, 1e308])
    x, y = np.meshgrid(vals, vals)
    v = np.column_stack((x.ravel(), y.ravel()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert np.array_equal(geometry.nonzero(v), np.hypot(v[:, 0], v[:, 1]) > 0.0)


def test_remembered_norms_are_the_norms_of_their_input() -> None:
    rng = np.random.default_rng(3)
    a = rng.standard_normal((5000, 2))
    b = a.copy()
    b[2500, 1] += 1.0  # same ends, one row different: must not be taken for a
    for v in (a, b, a.copy(), b, a[::-1].copy(), a):
        got = geometry.norm(v)
        assert same_bits(got, np.hypot(v[:, 0], v[:, 1]))
        assert not got.flags.writeable


def test_take_rows_is_fancy_indexing() -> None:
    rng = np.random.default_rng(4)
    a = rng.standard_normal((300, 2))
    idx = rng.integers(-300, 300, 500)
    assert same_bits(take_rows(a, idx), a[idx])


def brute_force_neighbours(pts: np.ndarray, q: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Every query point's k nearest points by (rounded distance, index), from all pairs."""
    d = np.sqrt((pts[None, :, 0] - q[:, None, 0]) ** 2 + (pts[None, :, 1] - q[:, None, 1]) ** 2)
    order = np.lexsort((np.broadcast_to(np.arange(len(pts)), d.shape), spatial_module.tie_key(d)))
    index = order[:, :k]
    return index, np.take_along_axis(d, index, axis=1)


@pytest.mark.parametrize("k", [1, 2, 3, 5])
def test_neighbour_query_is_exact_under_ties(k: int) -> None:
    """nearest_by_index ranks by (distance, lower index) even where ties straddle the k-th
    place (a lattice, coincident points, a pile of 30 bodies at one point, more than the
    first redo asks for), asked in agent order, a spatial order or any order, with or
    without a bound: the rows of a brute-force search, bit for bit."""
    rng = np.random.default_rng(k)
    lattice = np.stack(np.meshgrid(np.arange(30.0), np.arange(30.0)), -1).reshape(-1, 2)
    pile = np.full((30, 2), 15.5)
    pts = np.concatenate([lattice, lattice[:20], pile, rng.uniform(0, 30, (500, 2))])
    want = brute_force_neighbours(pts, pts, k)
    tree = PointIndex(pts)
    for order in (None, spatial_module.spatial_order(pts), rng.permutation(len(pts))):
        for points in (tree.data, pts.copy()):
            got = nearest_by_index(tree, points, k, order=order)
            assert same_bits(got[0], want[0]) and same_bits(got[1], want[1])
    # With a bound: the rows of the brute-force search, cut at the bound.
    far = want[1] > 1.2
    got = nearest_by_index(tree, pts, k, bound=1.2, order=spatial_module.spatial_order(pts))
    assert same_bits(got[0], np.where(far, -1, want[0]))
    assert same_bits(got[1], np.where(far, np.inf, want[1]))


def test_neighbour_query_distances_are_ckdtree_distances() -> None:
    """pykdtree's distances are scipy's cKDTree distances bit for bit, so the rankings and
    the nearest-agent distances the features read did not change with the switch."""
    rng = np.random.default_rng(8)
    pts = rng.uniform(0, 300, (20_000, 2))
    q = rng.uniform(0, 300, (5000, 2))
    want_d, want_i = cKDTree(pts).query(q, k=4)
    got_d, got_i = PointIndex(pts).query(q, 4)
    assert same_bits(got_d, want_d) and np.array_equal(got_i, want_i)


def test_pykdtree_runs_on_one_openmp_thread() -> None:
    """The query shares its work with World's helper thread; an OpenMP team of its own would
    spin on the core the helper needs. Other OpenMP runtimes (scikit-learn's) keep theirs."""
    threadpoolctl = pytest.importorskip("threadpoolctl")
    pools = [
        p
        for p in threadpoolctl.threadpool_info()
        if p["internal_api"] == "openmp" and "pykdtree" in p["filepath"]
    ]
    if sys.platform.startswith("linux"):  # its Linux wheels bring OpenMP; others may not
        assert pools
    assert all(p["num_threads"] == 1 for p in pools)


def test_pykdtree_runs_one_openmp_thread_in_the_main_and_helper_threads() -> None:
    """OpenMP keeps its thread count per thread: the module limits pykdtree's runtime in the
    thread that loads it and in its helper thread."""
    from threadpoolctl import ThreadpoolController

    def openmp_threads() -> list[int]:
        return [
            i["num_threads"] for i in ThreadpoolController().info() if "pykdtree" in i["filepath"]
        ]

    spatial_module._one_openmp_thread()
    assert set(openmp_threads()) <= {1}
    helper = spatial_module._helper_thread()
    if helper is not None:
        assert set(helper.submit(openmp_threads).result()) <= {1}


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_cells_find_exactly_the_touching_pairs(seed: int) -> None:
    """_ContactCells' pairs are those of a brute-force search, for points on a lattice of
    exactly the contact distance (pairs at exactly reach, on cell edges), coincident points
    and random crowded ones, asked for some agents at other positions than the cells'."""
    rng = np.random.default_rng(seed)
    lattice = np.stack(np.meshgrid(np.arange(12.0), np.arange(12.0)), -1).reshape(-1, 2)
    pts = np.concatenate([lattice, lattice[:7], rng.uniform(0, 12, (300, 2))])
    reach = 1.0
    cells = contacts_module._ContactCells(pts, reach)
    asked = np.sort(rng.choice(len(pts), 60, replace=False))
    moved = np.zeros(len(pts), dtype=bool)
    moved[asked[::2]] = True
    for pos in (pts, pts + np.where(moved[:, None], rng.uniform(-2, 2, pts.shape), 0.0)):
        got = {tuple(p) for p in cells.pairs_touching(pos, asked).tolist()}
        d = pos[:, None, :] - pos[None, :, :]
        close = d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] <= reach**2
        touching = {
            (i, j)
            for i in range(len(pts))
            for j in range(i + 1, len(pts))
            if close[i, j] and (i in set(asked) or j in set(asked))
        }
        # Pairs with an agent where the cells have it are all found; a pair of two agents
        # that both moved since may be missed (World never needs them), but never made up.
        assert {p for p in touching if not moved[list(p)].all()} <= got <= touching


@pytest.mark.parametrize("k", [1, 3])
def test_split_query_matches_one_query(k: int, monkeypatch) -> None:
    """query_knn's chunks, shared with the helper thread, give the rows of one query."""
    rng = np.random.default_rng(5)
    pts = rng.uniform(0, 100, (5000, 2))
    tree = PointIndex(pts)
    q = rng.uniform(0, 100, (4321, 2))
    d, i = tree.query(q, k, 2.0)
    for chunks in (1, 7, 16):
        monkeypatch.setattr(spatial_module, "SPLIT_QUERY_MIN", 10)
        monkeypatch.setattr(spatial_module, "SPLIT_CHUNKS", chunks)
        got = spatial_module.query_knn(tree, q, k, 2.0)
        assert same_bits(got[0], d) and same_bits(got[1], i)


def test_row_dot_is_einsum() -> None:
    """row_dot gives einsum's bits, signed zeros and non-finite products included."""
    rng = np.random.default_rng(11)
    u = rng.normal(size=(200_000, 2)) * rng.uniform(0.0, 1e3, (200_000, 1))
    v = rng.normal(size=(200_000, 2))
    special = np.array([0.0, -0.0, 1.0, -1.0, np.inf, -np.inf, np.nan, 5e-324, 1e308])
    su, sv = np.meshgrid(special, special)
    pairs = np.column_stack((su.ravel(), sv.ravel()))
    u = np.vstack([u, pairs, pairs[::-1], np.zeros((0, 2))])
    v = np.vstack([v, pairs[::-1], pairs])
    with np.errstate(all="ignore"):
        assert same_bits(world_module.row_dot(u, v), np.einsum("ij,ij->i", u, v))
        assert same_bits(world_module.row_dot(u[:0], v[:0]), np.einsum("ij,ij->i", u[:0], v[:0]))


def test_features_of_an_instance_are_evaluated_once_per_transit(monkeypatch) -> None:
    """An instance spread over several states has its features evaluated once for all of
    them, and every run is the same as with one evaluation per state group."""
    from hitabc.compiler.pipeline import library_from
    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import simulate

    program = RuntimeProgram(library_from("benchmarks/specs/bench.hitab"))

    def final(**kw) -> tuple[np.ndarray, np.ndarray]:
        w = simulate(
            program, "BenchSpread", {"Mid": 60}, 40, seed=3, until_done=False, **kw
        ).engine.world
        return w.pos.copy(), w.heading.copy()

    calls: list[int] = []
    real = Engine.agent_feature

    def counting(self, f, idx, shared=None):
        calls.append(len(idx))
        return real(self, f, idx, shared)

    monkeypatch.setattr(Engine, "agent_feature", counting)
    merged = final()
    merged_calls = len(calls)

    def one_group_at_a_time(self, stacks, groups, level, iid, is_agent):
        # The previous code: each state group evaluates its own features.
        for s, sub in groups:
            self._transit_group(stacks, sub, level, iid, s, is_agent)

    calls.clear()
    monkeypatch.setattr(Engine, "_transit_instance", one_group_at_a_time)
    plain = final()
    assert merged_calls < len(calls)
    assert same_bits(merged[0], plain[0]) and same_bits(merged[1], plain[1])


def test_features_share_their_resolved_targets(monkeypatch) -> None:
    """The features of one instance resolve each target once for all of them, and every
    run is the same as with a resolution per feature (as for a user's features)."""
    from hitabc.compiler.pipeline import library_from
    from hitabc.runtime import engine as engine_module
    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import simulate

    program = RuntimeProgram(library_from("benchmarks/specs/bench.hitab"))
    calls: list[str] = []
    real = Engine.resolve

    def counting(self, target, idx):
        calls.append(target)
        return real(self, target, idx)

    monkeypatch.setattr(Engine, "resolve", counting)

    def final() -> tuple[np.ndarray, np.ndarray, int]:
        calls.clear()
        w = simulate(program, "BenchMove", {"Mid": 60}, 40, seed=4, until_done=False).engine.world
        return w.pos.copy(), w.heading.copy(), len(calls)

    shared = final()
    monkeypatch.setattr(engine_module, "BUILTIN_NAMES", frozenset())
    plain = final()
    assert shared[2] < plain[2]
    assert same_bits(shared[0], plain[0]) and same_bits(shared[1], plain[1])


@pytest.mark.parametrize("m", [0, 1, 7, 150, 3000])
def test_unique_agents_is_np_unique(m: int) -> None:
    """Both of _unique_agents' paths (sort for few, mask for many) give np.unique's array."""
    ids = np.random.default_rng(m).integers(0, 10_000, (m, 2))
    got, want = contacts_module._unique_agents(ids, 10_000), np.unique(ids)
    assert got.dtype == want.dtype and np.array_equal(got, want)


def test_the_formation_test_answers_as_the_full_metrics() -> None:
    """formation_ok (criteria cheapest first, stopping at the first that fails) says what
    formation_metrics(...).ok says, on lines near and far from formed, headings wrapped
    past pi, coincident Head and Tail."""
    import math

    from hitabc.runtime.formation import Thresholds, formation_metrics, formation_ok

    rng = np.random.default_rng(1)
    t = Thresholds()
    held = 0
    for _ in range(4000):
        n = int(rng.integers(2, 30))
        angle = float(rng.choice([180.0, 90.0, 135.0, -135.0]))
        goal = (50.0, 50.0)
        head = int(rng.integers(n))
        hp = rng.uniform(20, 40, 2)
        g = math.atan2(goal[1] - hp[1], goal[0] - hp[0])
        line = g + math.radians(angle)
        u = np.array([math.cos(line), math.sin(line)])
        along = np.sort(rng.uniform(0.5, 1, n)).cumsum() * rng.uniform(0.9, 2)
        pos = hp + along[:, None] * u + rng.normal(0, rng.choice([0.0, 0.05, 0.3, 3.0]), (n, 2))
        pos[head] = hp
        tail = max(range(n), key=lambda i: -1.0 if i == head else float(along[i]))
        if rng.random() < 0.2:
            tail = int(rng.integers(n))
        heading = g + rng.normal(0, rng.choice([0.01, 0.1, 0.2, 3.0]), n)
        if rng.random() < 0.1:
            heading = heading + 2 * math.pi * rng.integers(-1, 2, n)
        expected = formation_metrics(pos, heading, head, tail, goal, angle).ok(t)
        assert formation_ok(pos, heading, head, tail, goal, angle, t) == expected
        held += expected
    assert held > 50


def test_picking_ranks_by_sorting_rows_matches_the_column_walk(monkeypatch) -> None:
    """_pick_ranks sorts each row for a few rows and walks columns for many: the same
    picks either way, -1 where a row has too few usable entries."""
    from hitabc.runtime import targets

    rng = np.random.default_rng(4)
    for _ in range(2000):
        m, c, r = int(rng.integers(1, 40)), int(rng.integers(1, 8)), int(rng.integers(1, 5))
        rows = rng.integers(-1, 50, (m, c))
        usable = rng.random((m, c)) < rng.random()
        monkeypatch.setattr(targets, "PICK_BY_SORT_MAX", 64)
        by_sort = targets._pick_ranks(rows, usable, r)
        monkeypatch.setattr(targets, "PICK_BY_SORT_MAX", -1)
        assert same_bits(by_sort, targets._pick_ranks(rows, usable, r))


def _grid_cases() -> list[tuple[np.ndarray, int]]:
    """Points for the grid query: uniform, on a lattice (ties and coincident points), on a
    line, clustered, in coincident triples, far from the origin; 1 to 9 neighbours."""
    rng = np.random.default_rng(11)
    cases = []
    for trial in range(60):
        n, k = int(rng.integers(1, 3000)), int(rng.integers(1, 10))
        kind = trial % 6
        if kind == 0:
            p = rng.uniform(0.0, 1000.0, (n, 2))
        elif kind == 1:
            p = np.round(rng.uniform(0.0, 25.0, (n, 2)))
        elif kind == 2:
            p = np.column_stack((rng.uniform(0.0, 500.0, n), np.full(n, 3.0)))
        elif kind == 3:
            p = rng.normal(100.0, 5.0, (n, 2))
        elif kind == 4:
            p = np.repeat(rng.uniform(0.0, 100.0, (n // 3 + 1, 2)), 3, axis=0)
        else:
            p = rng.uniform(0.0, 1.0, (n, 2)) * 40.0 + 1e6
        cases.append((p, k))
    cases += [(np.array([[1.0, 2.0]]), 1), (np.array([[1.0, 2.0]]), 3), (np.zeros((2, 2)), 4)]
    return cases


def test_grid_query_is_the_tree_query_row_for_row() -> None:
    for points, k in _grid_cases():
        found = spatial_module.grid_knn(points, k, least=1)
        assert found is not None
        tree = PointIndex(points)
        index, dist = nearest_by_index(tree, tree.data, k)
        assert same_bits(found[0], index) and same_bits(found[1], dist)


def test_keyed_grid_query_is_the_bounded_query_of_lifted_points() -> None:
    """With a key per point (a batch's episodes), each point finds only its own key's
    points, as the tree of points lifted by key, bounded by half the lift, finds them: row
    for row, bit for bit, with keys of one point, of fewer points than k, and of many."""
    rng = np.random.default_rng(5)
    for trial, (points, k) in enumerate(_grid_cases()):
        n = len(points)
        key = np.sort(rng.integers(0, 1 + trial % 7, n)) if trial % 2 else rng.integers(0, 4, n)
        key = np.unique(key, return_inverse=True)[1].astype(np.int64)
        found = spatial_module.grid_knn(points, k, least=1, key=key)
        assert found is not None
        tree = PointIndex(np.column_stack((points, key * 1e9)))
        index, dist = nearest_by_index(tree, tree.data, k, bound=5e8)
        assert same_bits(found[0], index) and same_bits(found[1], dist)


def test_grid_query_declines_what_cells_cannot_hold() -> None:
    assert spatial_module.grid_knn(np.zeros((0, 2)), 3, least=0) is None
    assert spatial_module.grid_knn(np.array([[0.0, 1.0], [np.nan, 2.0]]), 1, least=1) is None
    piled = np.vstack([np.zeros((500, 2)), np.random.default_rng(0).uniform(0, 9, (500, 2))])
    assert spatial_module.grid_knn(piled, 3, least=1) is None
    assert spatial_module.grid_knn(piled[500:520], 3) is None  # below GRID_KNN_MIN


def test_world_neighbours_from_the_grid_are_the_trees(monkeypatch) -> None:
    params = world_module.WorldParams(width=400.0, height=400.0)
    world = World.scatter([6000], np.random.default_rng(3), params=params)
    world.pos[:40] = world.pos[40:80]  # some coincident agents
    world.pos[100:200] = np.round(world.pos[100:200])
    grid = world.neighbours(6)
    monkeypatch.setattr(spatial_module, "GRID_KNN_MIN", 10**9)
    world.invalidate()
    tree = world.neighbours(6)
    assert same_bits(grid[0], tree[0]) and same_bits(grid[1], tree[1])


def test_the_orientation_criterion_is_the_largest_angle_measured_one_by_one() -> None:
    """_orientation_within answers as max(_angle_deg(h - h_head)) <= limit, with the limit
    set to that very maximum, for headings wrapped or not, and differences of exactly pi,
    3 pi and their floating-point neighbours."""
    import math

    from hitabc.runtime.formation import _angle_deg, _orientation_within

    rng = np.random.default_rng(3)
    pi3 = 3 * math.pi
    specials = [0.0, math.pi, -math.pi, 2 * math.pi, pi3, -pi3, np.nextafter(math.pi, 0.0)]
    specials += [np.nextafter(math.pi, 4.0), np.nextafter(pi3, 0.0), np.nextafter(pi3, 10.0)]
    for trial in range(3000):
        n = int(rng.integers(1, 40))
        if trial % 3 == 0:
            h0 = rng.uniform(-7, 7)
            heading = np.array([h0] + [h0 + rng.choice(specials) for _ in range(n - 1)])
        elif trial % 3 == 1:
            heading = rng.uniform(0, 2 * math.pi, n)
        else:
            heading = rng.normal(0, rng.choice([0.01, 0.2, 3.0, 8.0]), n)
        head = int(rng.integers(n))
        largest = max(_angle_deg(float(h) - float(heading[head])) for h in heading)
        for limit in (12.0, 180.0, largest, float(np.nextafter(largest, 0.0))):
            assert _orientation_within(heading, head, limit) == (largest <= limit)


def _formation_case(
    rng: np.random.Generator, angle: float
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """One formation at `angle` near formed or far from it (as the test of formation_ok
    draws them): positions, headings, Head, Tail."""
    import math

    n = int(rng.integers(2, 30))
    head = int(rng.integers(n))
    hp = rng.uniform(20, 40, 2)
    g = math.atan2(50.0 - hp[1], 50.0 - hp[0])
    line = g + math.radians(angle)
    u = np.array([math.cos(line), math.sin(line)])
    along = np.sort(rng.uniform(0.5, 1, n)).cumsum() * rng.uniform(0.9, 2)
    spread = rng.choice([0.0, 0.0, 0.01, 0.05, 0.3, 3.0])
    pos = hp + along[:, None] * u + rng.normal(0, spread, (n, 2))
    pos[head] = hp
    tail = max(range(n), key=lambda i: -1.0 if i == head else float(along[i]))
    if rng.random() < 0.1:
        tail = int(rng.integers(n))
    heading = g + rng.normal(0, rng.choice([0.001, 0.001, 0.01, 0.1, 3.0]), n)
    if rng.random() < 0.1:
        heading = heading + 2 * math.pi * rng.integers(-2, 3, n)
    return pos, heading, head, tail


def test_many_formations_are_tested_as_each_alone() -> None:
    """formation_ok_many answers for each formation of a batch what formation_ok answers
    for it alone, over batches of 1 to 40 formations of 2 to 29 agents, near formed and far
    from it; some of them hold, most do not."""
    from hitabc.runtime.formation import Thresholds, formation_ok, formation_ok_many

    rng = np.random.default_rng(4)
    t = Thresholds()
    held = asked = 0
    for _ in range(300):
        angle = float(rng.choice([180.0, 90.0, 135.0, -135.0]))
        cases = [_formation_case(rng, angle) for _ in range(int(rng.integers(1, 41)))]
        gap = int(rng.integers(0, 3))  # rows of no formation between them
        pos, heading, starts, stops, heads, tails, goals = [], [], [], [], [], [], []
        at = 0
        for p, h, head, tail in cases:
            pos += [p, np.zeros((gap, 2))]
            heading += [h, np.zeros(gap)]
            starts.append(at)
            stops.append(at + len(p))
            heads.append(at + head)
            tails.append(at + tail)
            goals.append((50.0, 50.0))
            at += len(p) + gap
        got = formation_ok_many(
            np.concatenate(pos),
            np.concatenate(heading),
            np.array(starts),
            np.array(stops),
            np.array(heads),
            np.array(tails),
            np.array(goals),
            angle,
            t,
        )
        want = [formation_ok(p, h, hd, tl, (50.0, 50.0), angle, t) for p, h, hd, tl in cases]
        assert got.tolist() == want
        held += sum(want)
        asked += len(want)
    assert 0.05 * asked < held < 0.9 * asked


def test_the_stacked_projections_are_each_formations_own() -> None:
    """_projections' stacked matmuls give, bit for bit, each formation's own rel @ u and
    rel @ (-w1, w0), as formation_ok computes them (w = tv / |tv|, or u when tv is 0)."""
    import math

    from hitabc.runtime.formation import _projections

    rng = np.random.default_rng(9)
    for _ in range(200):
        sizes = rng.integers(1, 30, int(rng.integers(1, 40)))
        offset = np.concatenate(([0], np.cumsum(sizes)))
        rel = rng.normal(0.0, 20.0, (int(offset[-1]), 2))
        line = rng.uniform(-7.0, 7.0, len(sizes))
        tv = rng.normal(0.0, 10.0, (len(sizes), 2))
        tv[rng.random(len(sizes)) < 0.1] = 0.0
        along, across = _projections(rel, offset, line, tv)
        for f in range(len(sizes)):
            a, b = int(offset[f]), int(offset[f + 1])
            u = np.array([math.cos(float(line[f])), math.sin(float(line[f]))])
            length = math.hypot(float(tv[f, 0]), float(tv[f, 1]))
            w = tv[f] / length if length > 0 else u
            assert same_bits(along[a:b], rel[a:b].copy() @ u)
            assert same_bits(across[a:b], rel[a:b].copy() @ np.array([-w[1], w[0]]))
