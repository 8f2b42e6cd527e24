"""The 2D world as arrays of agents: positions, headings, hierarchy membership and
associations, with one vectorised motion step and a per-tick neighbour cache."""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from hitabc.core.errors import RunError

#: Distances are ranked after rounding to this many decimals (see tie_key).
TIE_DECIMALS = 9

#: Golden angle: spreads the push-apart directions of exactly coincident bodies.
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))

#: Most rounds of putting jammed agents back; each round is one search of the contact cells.
REVERT_ROUNDS = 32

#: Contact searches after the first bucket agents by square cells this much wider than the
#: contact distance: then any two agents within contact distance lie in the same or
#: neighbouring cells even after the rounding of position / cell (well under 1e-9 of a
#: cell for fields up to 1e6 wide), so the cells give a superset of the touching pairs,
#: which the exact distance test then filters (speed only).
CELL_WIDENING = 1.0 + 1e-6

#: The shared neighbour query asks the agents in a spatial order in worlds of at least this
#: size (speed only).
KNN_ORDER_MIN = 1000

#: Nearest-neighbour queries of at least SPLIT_QUERY_MIN points are cut into SPLIT_CHUNKS
#: chunks that this thread and one helper thread take in turn (pykdtree releases the GIL
#: while it searches); speed only, since every row's search is independent.
SPLIT_QUERY_MIN = 4000
SPLIT_CHUNKS = 16

#: The shared query's spatial order (World._query_order) is made anew this often, in ticks.
KNN_ORDER_TICKS = 16

#: Leaf size of the k-nearest-neighbour trees (pykdtree's default; speed only).
KNN_LEAF_SIZE = 16

#: World.prepare_motion starts the contact search early only in worlds of at least this size.
PREPARE_MIN = 2000
#: step_motion repairs a prepared contact search for at most this share of the agents
#: (their commands differ from the prepared ones); beyond it, it searches afresh.
PATCH_MAX_SHARE = 0.1

#: Pushes separate a pair to (2 + PUSH_MARGIN) * radius, not just 2 * radius: an agent with
#: several contacts gets partly cancelling pushes, and the margin absorbs that residue, so
#: a typical tick settles in one or two passes instead of creeping toward contact.
PUSH_MARGIN = 0.02


#: Centre distance, in radii, within which a steering agent slides along its nearest agent
#: instead of pressing into it.
CONTACT = 2.2


@dataclass(frozen=True)
class WorldParams:
    """Physical constants of the world. Angles are stored in radians."""

    width: float = 100.0
    height: float = 100.0
    speed: float = 0.5
    turn_rate: float = math.radians(15.0)
    radius: float = 0.5
    sense_range: float = 3.0
    sense_cone: float = math.radians(45.0)
    #: Largest deflection, at contact, that avoidance adds to a steering direction.
    avoid_gain: float = math.radians(90.0)
    #: Agents standing still are not pushed by agents moving into them (robots brake).
    hold_ground: bool = True
    #: A steering action toward a point (not an agent's body) stops this close to it.
    arrive_tolerance: float = 0.1
    #: MoveToMidpoint stops this close to its midpoint: agents spacing a line settle finer
    #: than agents arriving somewhere, or the spacing errors add up along a long line.
    midpoint_tolerance: float = 0.002
    #: MoveToMidpoint backs straight up, without turning round, to a midpoint behind it
    #: (bearing beyond 90 degrees) closer than this.
    shuffle_reach: float = 1.0
    #: MoveToLine keeps its goal this far from both ends of the segment (a body diameter),
    #: so agents gather between the endpoint agents rather than against them.
    line_clearance: float = 1.0
    #: Steering moves at full speed only while the heading error is below this.
    facing_tolerance: float = math.radians(45.0)
    #: Relaxation passes of the collision resolver per tick (it stops early when clean).
    collision_passes: int = 1
    #: Orbit and OrbitNeg go round their centre at most this angle a tick (slower than full
    #: speed within 0.5 / orbit_step of it), so that a window of a few degrees in which a
    #: controller stops the circling is never stepped over.
    orbit_step: float = math.radians(2.0)
    #: The field's edges wrap round (a scenario's `field W x H toroidal`): an agent leaving
    #: one edge comes back at the opposite one. Sensing and distances do not wrap.
    toroidal: bool = False


def push_share(moving_i: np.ndarray, moving_j: np.ndarray) -> np.ndarray:
    """The part of a touching pair's overlap that agent i is pushed back (j takes the rest):
    all of it for a mover against a standing agent, half when both move or neither does."""
    return np.where(moving_i == moving_j, 0.5, np.where(moving_i, 1.0, 0.0))


def take_rows(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """a[idx] for an integer index array (never a mask): the same rows, copied by np.take,
    which this numpy (2.4) runs about ten times faster than fancy indexing of a 2-D array
    (8 us against 90 us for 10k rows of two floats)."""
    return np.take(a, idx, axis=0)


def row_dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """np.einsum("ij,ij->i", u, v) for (n, 2) arrays, bit for bit, at a third of the cost
    (15 against 43 us for 10k rows): einsum sums the products onto a 0.0 accumulator, in
    column order, so (0.0 + u0 v0) + u1 v1 is the same sum; the 0.0 is what turns a -0.0
    first product into +0.0, as einsum does."""
    out = u[:, 0] * v[:, 0]
    out += 0.0
    out += u[:, 1] * v[:, 1]
    return out


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians into (-pi, pi]: pi - np.mod(pi - a, 2 pi), bit for bit."""
    return np.pi - _mod_two_pi(np.pi - a)


def _mod_two_pi(u: np.ndarray) -> np.ndarray:
    """np.mod(u, 2 pi), bit for bit, without np.mod's slow general path (130 us for 10k
    values; this is a sixth) for the usual -2 pi < u < 4 pi. There numpy's exact fmod
    step gives u, or u - 2 pi (exact, by Sterbenz) from 2 pi up; a negative remainder then
    gets 2 pi added, and a zero one is +0.0. Adding and subtracting 0.0 or 2 pi (the masks
    times 2 pi) does the same; other values (large, inf, NaN) still go through np.mod."""
    two_pi = 2.0 * np.pi
    u = np.asarray(u, dtype=np.float64)
    out = (u + two_pi * (u < 0.0)) - two_pi * (u >= two_pi)
    odd = ~((u > -two_pi) & (u < 2.0 * two_pi))
    if odd.any():
        out[odd] = np.mod(u[odd], two_pi)
    return out


_helper: tuple[int, ThreadPoolExecutor] | None = None


def _helper_thread() -> ThreadPoolExecutor | None:
    """The one helper thread of this process (a new one after a fork); None on one core."""
    global _helper
    if (os.cpu_count() or 1) < 2:
        return None
    if _helper is None or _helper[0] != os.getpid():
        _helper = (os.getpid(), ThreadPoolExecutor(1, thread_name_prefix="hitabc-query"))
    return _helper[1]


def _one_thread_kdtree() -> type:
    """pykdtree's KDTree, its OpenMP runtime started with one thread (it reads the setting
    when it loads, and the process's environment is left as it was): large queries are
    shared with this module's own helper thread instead (query_knn), which balances
    itself when the other core is busy, and an OpenMP thread left spinning after a query
    would take the core the helper needs for the contact search."""
    saved = os.environ.get("OMP_NUM_THREADS")
    os.environ["OMP_NUM_THREADS"] = "1"
    try:
        from pykdtree.kdtree import KDTree
    finally:
        if saved is None:
            del os.environ["OMP_NUM_THREADS"]
        else:
            os.environ["OMP_NUM_THREADS"] = saved
    return KDTree


KDTree = _one_thread_kdtree()


def query_knn(
    tree: PointIndex, points: np.ndarray, k: int, bound: float = np.inf
) -> tuple[np.ndarray, np.ndarray]:
    """tree.query(points, k, bound), row for row. A large query is cut into chunks that this
    thread and the helper thread take one at a time from a shared counter, so the work
    balances itself when the other core is busy: with both cores free it takes about two
    thirds of the time of one query (10k points: 3.0 against 4.5 ms), and no more than that
    one query when the helper never gets a core."""
    m = len(points)
    helper = _helper_thread() if m >= SPLIT_QUERY_MIN else None
    if helper is None:
        return tree.query(points, k, bound)
    tree.build()  # once, before two threads use it
    dist = np.empty((m, k))
    index = np.empty((m, k), dtype=np.int64)
    cuts = np.linspace(0, m, SPLIT_CHUNKS + 1).astype(np.int64).tolist()
    chunks = iter(range(SPLIT_CHUNKS))
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                c = next(chunks, None)
            if c is None:
                return
            lo, hi = cuts[c], cuts[c + 1]
            dist[lo:hi], index[lo:hi] = tree.query(points[lo:hi], k, bound)

    job = helper.submit(work)
    try:
        work()
    finally:
        # A helper that has not started yet finds nothing left: no need to wait for it.
        if not job.cancel():
            job.result()
    return dist, index


class PointIndex:
    """k-nearest-neighbour searches over fixed points (2-D positions, or lifted 3-D ones),
    on a pykdtree tree built at the first query: it builds in 70% and answers in 50-70% of
    cKDTree's time, with the same distances bit for bit (the sum of squared differences,
    then its square root)."""

    def __init__(self, points: np.ndarray) -> None:
        # A copy, as cKDTree makes one: the index stays valid if the points change after.
        self.data = np.array(points, dtype=np.float64, order="C")
        self.n = len(self.data)
        self._knn: Any = None  # a KDTree, built on first use

    def query(
        self, points: np.ndarray, k: int, bound: float = np.inf
    ) -> tuple[np.ndarray, np.ndarray]:
        """(dist (m, k), index (m, k)) of the k nearest points, nearest first, as
        cKDTree.query gives them: a missing neighbour is index n, distance inf."""
        m = len(points)
        dist, index = self.build().query(
            np.ascontiguousarray(points, dtype=np.float64),
            k=k,
            distance_upper_bound=None if bound == np.inf else bound,
        )
        return dist.reshape(m, k), index.reshape(m, k).astype(np.int64)

    def build(self) -> Any:
        if self._knn is None:
            self._knn = KDTree(self.data, leafsize=KNN_LEAF_SIZE)
        return self._knn


def nearest_by_index(
    tree: PointIndex,
    points: np.ndarray,
    k: int,
    bound: float = np.inf,
    order: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The k nearest tree points of each query point as (index (m, k), distance (m, k)),
    ordered by distance and then by lower index, exactly even under ties; a missing
    neighbour is index -1, distance inf. One extra column shows whether a tie straddles
    the k-th place; only such (rare) rows are redone with every point within reach.
    The points are asked in `order` when given (a permutation of the rows, see
    spatial_order; speed only, as every row's search is independent)."""
    m, kq = len(points), min(k + 1, tree.n)
    if m == 0 or kq == 0:
        return np.full((m, k), -1, dtype=np.int64), np.full((m, k), np.inf)
    if order is None:
        dist, index = query_knn(tree, points, kq, bound)
    else:
        answer = query_knn(tree, take_rows(points, order), kq, bound)
        dist, index = _rows_in_callers_order(answer, order)
    index, dist, key = _sort_ties(index, dist)
    if kq > k:
        tied = np.flatnonzero(np.isfinite(dist[:, k]) & (key[:, k] == key[:, k - 1]))
        if len(tied):
            index[tied, :k], dist[tied, :k] = _redo_tied_rows(
                tree, points[tied], dist[tied, k - 1] + 10.0**-TIE_DECIMALS, k
            )
        index, dist = index[:, :k], dist[:, :k]
    if kq < k:
        index = np.hstack([index, np.full((m, k - kq), tree.n, dtype=index.dtype)])
        dist = np.hstack([dist, np.full((m, k - kq), np.inf)])
    return np.where(index < tree.n, index, -1), dist


def spatial_order(points: np.ndarray) -> np.ndarray:
    """A permutation of 2-D points by square cells, row after row of cells, about one point
    a cell: queries asked in this order walk the same tree nodes one after another, which
    makes a query of 10k-100k agents' own positions 35-55% faster than in agent order (the
    cells' size hardly matters)."""
    x, y = points[:, 0], points[:, 1]
    # Column by column: min over axis 0 of a two-column array costs several times as much.
    x0, y0 = x.min(), y.min()
    per_side = math.ceil(math.sqrt(len(points)))
    side = max(x.max() - x0, y.max() - y0, 1e-300) / per_side
    cx = np.floor((x - x0) / side).astype(np.int64)
    cy = np.floor((y - y0) / side).astype(np.int64)
    return np.argsort(cx * (per_side + 1) + cy)


def _rows_in_callers_order(
    arrays: tuple[np.ndarray, ...], order: np.ndarray
) -> tuple[np.ndarray, ...]:
    """Rows answered in `order` (row r answers row order[r]) put back in the callers' order."""
    inverse = np.empty_like(order)
    inverse[order] = np.arange(len(order))
    return tuple(take_rows(a, inverse) for a in arrays)


def tie_key(dist: np.ndarray) -> np.ndarray:
    """Distances as compared for ranking: rounded to TIE_DECIMALS, so that two distances
    equal but for floating-point noise count as a tie, broken by the lower index (the
    reference implementation rounds the same way)."""
    return np.round(dist, TIE_DECIMALS)


def _sort_ties(index: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, ...]:
    """Reorder rows already sorted by distance so that equal distances go by lower index;
    also return the reordered tie keys. Only rows with a tie are sorted (a few of 10k in a
    typical tick): any other row is already in (distance, index) order. Sorts in place:
    the arrays are the fresh ones a query returned."""
    key = tie_key(dist)
    if dist.shape[1] < 2:
        return index, dist, key
    # Column by column: np.any(..., axis=1) over rows this short costs 7x as much.
    tie = key[:, 1] == key[:, 0]
    for c in range(2, key.shape[1]):
        tie |= key[:, c] == key[:, c - 1]
    tied = np.flatnonzero(tie)
    if len(tied) == 0:
        return index, dist, key
    order = np.lexsort((index[tied], key[tied]), axis=-1)
    for a in (index, dist, key):
        a[tied] = np.take_along_axis(a[tied], order, axis=1)
    return index, dist, key


def _redo_tied_rows(
    tree: PointIndex, points: np.ndarray, reach: np.ndarray, k: int
) -> tuple[np.ndarray, np.ndarray]:
    """Every tree point within `reach` of each query point, ranked by (distance, index).
    The candidates come from k-nearest queries asked for more neighbours until each row's
    last one lies beyond its reach (or every point is in); their distances are then
    computed here, so they do not depend on how they were found."""
    m = len(points)
    row_parts, cand_parts = [], []
    ask, want = np.arange(m), min(tree.n, max(2 * k + 2, 8))
    while len(ask):
        dist, index = tree.query(points[ask], want, float(np.max(reach[ask])))
        found = dist <= reach[ask, None]
        counts = found.sum(axis=1)
        done = (counts < want) | (want == tree.n)
        row_parts.append(np.repeat(ask[done], counts[done]))
        cand_parts.append(index[done][found[done]])
        ask, want = ask[~done], min(tree.n, 4 * want)
    row, cand = np.concatenate(row_parts), np.concatenate(cand_parts)
    d = np.sqrt(np.sum((tree.data[cand] - points[row]) ** 2, axis=1))
    order = np.lexsort((cand, tie_key(d), row))
    row, cand, d = row[order], cand[order], d[order]
    counts = np.bincount(row, minlength=m)
    place = np.arange(len(row)) - np.repeat(np.cumsum(counts) - counts, counts)
    keep = place < k
    index = np.full((m, k), tree.n, dtype=np.int64)
    dist = np.full((m, k), np.inf)
    index[row[keep], place[keep]] = cand[keep]
    dist[row[keep], place[keep]] = d[keep]
    return index, dist


def _pressing(pairs: np.ndarray, pos: np.ndarray, before: np.ndarray) -> np.ndarray:
    """The agents of still-touching pairs to put back: in each pair, the one whose move this
    tick went farther toward the other (along the line between where both started), or both
    when they came equally close. An agent moving along, or away, is not held back by one
    running into it from the side."""
    i, j = pairs[:, 0], pairs[:, 1]
    nx = before[j, 0] - before[i, 0]
    ny = before[j, 1] - before[i, 1]
    closing_i = (pos[i, 0] - before[i, 0]) * nx + (pos[i, 1] - before[i, 1]) * ny
    closing_j = -((pos[j, 0] - before[j, 0]) * nx + (pos[j, 1] - before[j, 1]) * ny)
    return np.concatenate((i[closing_i >= closing_j], j[closing_j >= closing_i]))


def _unique_agents(ids: np.ndarray, n: int) -> np.ndarray:
    """np.unique(ids) for agent indices 0..n-1: the same sorted values. Many of them (a
    crowded tick's thousands) are marked in a mask over the n agents instead of sorted:
    13 us against 510 us for 6,000 of 10k agents; few are still sorted, as a mask of a
    large world costs more than sorting them."""
    ids = np.ravel(ids)
    if len(ids) * 100 < n:
        return np.unique(ids)
    seen = np.zeros(n, dtype=bool)
    seen[ids] = True
    return np.flatnonzero(seen)


def _empty_obstacles() -> np.ndarray:
    return np.zeros((0, 3))


def _empty_boxes() -> np.ndarray:
    return np.zeros((0, 4))


@dataclass(eq=False)
class World:
    """Struct-of-arrays state of N agents; every per-agent array has length N."""

    pos: np.ndarray
    heading: np.ndarray
    agent_type: np.ndarray
    controller: np.ndarray
    group: np.ndarray
    assoc_agent: np.ndarray
    assoc_point: np.ndarray
    assoc_valid: np.ndarray
    memory: np.ndarray
    params: WorldParams = field(default_factory=WorldParams)
    markers: dict[str, tuple[float, float]] = field(default_factory=dict)
    obstacles: np.ndarray = field(default_factory=_empty_obstacles)
    #: Axis-aligned boxes agents cannot enter, one row (x0, y0, x1, y1) each.
    boxes: np.ndarray = field(default_factory=_empty_boxes)
    #: Incremented by every motion step; caches (here and in resolvers) key on it.
    tick: int = 0
    _tree: PointIndex | None = field(default=None, init=False, repr=False)
    _knn: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)
    _knn_k: int = field(default=2, init=False, repr=False)
    #: The spatial order the shared query asks the agents in, and the tick it was made.
    _knn_order: tuple[int, np.ndarray] | None = field(default=None, init=False, repr=False)
    _nn: tuple[object, np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)
    _prepared: _PreparedMotion | None = field(default=None, init=False, repr=False)
    #: Which agents were commanded to move this tick (collisions push them, not the others).
    _moving: np.ndarray = field(
        default_factory=lambda: np.zeros(0, dtype=bool), init=False, repr=False
    )
    #: Positions at the start of the last tick (None before the first), for `Speed`.
    prev_pos: np.ndarray | None = field(default=None, init=False, repr=False)

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_arrays(
        cls,
        pos: np.ndarray,
        heading: np.ndarray | None = None,
        agent_type: np.ndarray | None = None,
        controller: np.ndarray | None = None,
        group: np.ndarray | None = None,
        params: WorldParams | None = None,
        markers: Mapping[str, tuple[float, float]] | None = None,
        obstacles: np.ndarray | None = None,
    ) -> World:
        """A world from positions; unspecified arrays get neutral values (no hierarchy)."""
        pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        n = len(pos)

        def ints(a: np.ndarray | None, default: int) -> np.ndarray:
            return np.full(n, default, dtype=np.int64) if a is None else np.array(a, np.int64)

        obst = _empty_obstacles() if obstacles is None else np.array(obstacles, np.float64)
        return cls(
            pos=pos,
            heading=np.zeros(n) if heading is None else np.array(heading, dtype=np.float64),
            agent_type=ints(agent_type, 0),
            controller=ints(controller, -1),
            group=ints(group, -1),
            assoc_agent=np.full(n, -1, dtype=np.int64),
            assoc_point=np.zeros((n, 2)),
            assoc_valid=np.zeros(n, dtype=bool),
            memory=np.zeros(n),
            params=params or WorldParams(),
            markers={k: (float(v[0]), float(v[1])) for k, v in (markers or {}).items()},
            obstacles=obst.reshape(-1, 3),
        )

    @classmethod
    def scatter(
        cls,
        counts_per_type: Sequence[int],
        rng: np.random.Generator,
        params: WorldParams | None = None,
        margin: float = 1.0,
        markers: Mapping[str, tuple[float, float]] | None = None,
        obstacles: np.ndarray | None = None,
        max_rounds: int = 200,
    ) -> World:
        """Agents of type t (counts_per_type[t] of them) placed uniformly at random, at least
        `margin` from the field edges, touching neither each other nor obstacles."""
        params = params or WorldParams()
        n = int(sum(counts_per_type))
        agent_type = np.repeat(np.arange(len(counts_per_type)), counts_per_type)
        world = cls.from_arrays(
            np.zeros((n, 2)),
            agent_type=agent_type,
            params=params,
            markers=markers,
            obstacles=obstacles,
        )
        lo = np.array([margin + params.radius] * 2)
        hi = np.array([params.width, params.height]) - lo
        if np.any(hi < lo):
            raise RunError(f"field {params.width} x {params.height} too small for margin {margin}")
        redo = np.arange(n)
        for _ in range(max_rounds):
            world.pos[redo] = rng.uniform(lo, hi, size=(len(redo), 2))
            redo = world._overlapping_bodies()
            if len(redo) == 0:
                break
        else:
            raise RunError(f"cannot place {n} agents without overlap: the field is too crowded")
        world.heading[:] = wrap_angle(rng.uniform(-np.pi, np.pi, size=n))
        return world

    def _overlapping_bodies(self) -> np.ndarray:
        """Indices to re-place: the higher index of each touching pair, and agents in obstacles."""
        r = self.params.radius
        pairs = cKDTree(self.pos).query_pairs(2.0 * r, output_type="ndarray")
        bad = np.zeros(self.n, dtype=bool)
        if len(pairs):
            bad[pairs.max(axis=1)] = True
        if len(self.obstacles):
            d = np.hypot(*(self.pos[:, None, :] - self.obstacles[None, :, :2]).transpose(2, 0, 1))
            bad |= np.any(d <= self.obstacles[None, :, 2] + r, axis=1)
        if len(self.boxes):
            bad |= np.any(box_distance(self.pos, self.boxes)[0] <= r, axis=1)
        return np.flatnonzero(bad)

    @property
    def n(self) -> int:
        return len(self.pos)

    # -- neighbour cache ----------------------------------------------------------------

    def invalidate(self) -> None:
        """Drop per-tick caches; call after changing `pos` or hierarchy arrays by hand."""
        self._tree = None
        self._knn = None
        self.tick += 1

    def tree(self) -> PointIndex:
        """The neighbour index of all agent positions, made at most once per tick."""
        if self._tree is None:
            self._tree = PointIndex(self.pos)
        return self._tree

    def want_neighbours(self, k: int) -> None:
        """Declare that up to k nearest agents (self included) will be asked for, so the one
        shared query per tick fetches enough columns for every user."""
        if k > self._knn_k:
            self._knn_k = k
            self._knn = None

    def neighbours(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(index (N, k), distance (N, k)): each agent's k nearest agents, self included, by
        distance then lower index; missing columns are index -1, distance inf."""
        if k > self._knn_k:
            self.want_neighbours(k)
        if self._knn is None:
            self._knn = self._query_neighbours(self._knn_k)
        index, dist = self._knn
        return index[:, :k], dist[:, :k]

    def _query_neighbours(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        tree = self.tree()
        return nearest_by_index(tree, tree.data, k, order=self._query_order())

    def _query_order(self) -> np.ndarray | None:
        """The order of the shared query in large worlds: made anew every KNN_ORDER_TICKS
        ticks, as agents move little in between (speed only)."""
        if self.n < KNN_ORDER_MIN:
            return None
        made = self._knn_order
        if made is None or len(made[1]) != self.n or self.tick - made[0] >= KNN_ORDER_TICKS:
            made = self._knn_order = (self.tick, spatial_order(self.pos))
        return made[1]

    def nearest_neighbour(self) -> tuple[np.ndarray, np.ndarray]:
        """(index (N,), distance (N,)) of each agent's nearest other agent; -1 and inf when
        alone. One k-d tree query per tick serves every caller."""
        index, dist = self.neighbours(2)
        # Every steering agent asks several times a tick: keep the answer while the shared
        # query it was read from is the current one.
        if self._nn is not None and self._nn[0] is self._knn:
            return self._nn[1], self._nn[2]
        # Self is normally column 0; a body exactly on top of a lower-indexed one is not.
        first_is_self = index[:, 0] == np.arange(self.n)
        nn = np.where(first_is_self, index[:, 1], index[:, 0])
        nd = np.where(first_is_self, dist[:, 1], dist[:, 0])
        self._nn = (self._knn, nn, nd)
        return nn, nd

    # -- motion -------------------------------------------------------------------------

    def step_motion(self, speed_cmd: np.ndarray, turn_cmd: np.ndarray) -> None:
        """Advance every agent one tick: turn (clipped to the turn rate), then move along the
        new heading (speed clipped to +-speed), stay in the field, and separate overlaps."""
        prepared, self._prepared = self._prepared, None
        changed = None
        if prepared is not None:
            changed = prepared.changed_rows(self, speed_cmd, turn_cmd)
            if changed is None or len(changed) > self.n * PATCH_MAX_SHARE:
                prepared.job.cancel()
                prepared, changed = None, None
        if prepared is not None and changed is not None and len(changed) == 0:
            speed, heading, pos = prepared.speed, prepared.moved_heading, prepared.moved
        else:
            speed, heading, pos = self._moved(speed_cmd, turn_cmd)
        before = self.pos.copy()
        self._moving = speed != 0.0
        # In place, so arrays handed out earlier (world.pos) stay this world's arrays.
        self.heading[:] = heading
        self.pos[:] = pos
        self.invalidate()
        self._resolve_collisions(before, prepared, changed)
        self.prev_pos = before

    def prepare_motion(self, speed_cmd: np.ndarray, turn_cmd: np.ndarray) -> None:
        """Start the first contact search of step_motion(speed_cmd, turn_cmd) on the helper
        thread (a k-d tree of the moved agents and its touching pairs, 2.5 ms at 10k agents)
        while the caller does other work that leaves the world as it is (the engine runs
        the transition functions, with commands guessed from the states before them).
        step_motion uses it only if the world is still the same, and redoes the search for
        the agents whose commands are not (at most PATCH_MAX_SHARE of them); nothing here
        changes the world. Speed only: the pairs are the same either way."""
        self._prepared = None
        helper = _helper_thread() if self.n >= PREPARE_MIN else None
        if helper is None:
            return
        speed_cmd = np.array(speed_cmd, dtype=np.float64)
        turn_cmd = np.array(turn_cmd, dtype=np.float64)
        speed, heading, pos = self._moved(speed_cmd, turn_cmd)
        self._prepared = _PreparedMotion(
            tick=self.tick,
            pos=self.pos.copy(),
            heading=self.heading.copy(),
            obstacles=self.obstacles,
            params=self.params,
            speed_cmd=speed_cmd,
            turn_cmd=turn_cmd,
            speed=speed,
            moved_heading=heading,
            moved=pos,
            job=helper.submit(_contact_search, pos, 2.0 * self.params.radius),
        )

    def _moved(
        self, speed_cmd: np.ndarray, turn_cmd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(clipped speed, new heading, new position kept in bounds) before collisions."""
        p = self.params
        turn = np.clip(np.asarray(turn_cmd, dtype=np.float64), -p.turn_rate, p.turn_rate)
        speed = np.clip(np.asarray(speed_cmd, dtype=np.float64), -p.speed, p.speed)
        heading = wrap_angle(self.heading + turn)
        pos = self.pos + speed[:, None] * np.column_stack((np.cos(heading), np.sin(heading)))
        self._keep_in_bounds(pos)
        return speed, heading, pos

    def _keep_in_bounds(self, pos: np.ndarray | None = None) -> None:
        pos = self.pos if pos is None else pos
        self._push_out_of_obstacles(pos)
        self._clamp_to_field(pos)

    def _clamp_to_field(self, pos: np.ndarray) -> None:
        if self.params.toroidal:
            np.mod(pos[:, 0], self.params.width, out=pos[:, 0])
            np.mod(pos[:, 1], self.params.height, out=pos[:, 1])
            return
        r = self.params.radius
        np.clip(pos[:, 0], r, self.params.width - r, out=pos[:, 0])
        np.clip(pos[:, 1], r, self.params.height - r, out=pos[:, 1])

    def _resolve_collisions(
        self,
        before: np.ndarray,
        prepared: _PreparedMotion | None = None,
        changed: np.ndarray | None = None,
    ) -> None:
        """Relaxation passes push every touching pair apart symmetrically, which lets agents
        slide past each other. In a jam the passes cannot keep up; agents still touching
        after them are put back where they started the tick (a clean state), repeatedly,
        until no pair touches: a blocked agent simply does not move this tick."""
        if self.n < 2:
            return
        # A job the helper thread has not started yet (its core is busy) is done here.
        reach = 2.0 * self.params.radius
        if prepared is not None and not prepared.job.cancel():
            pairs = prepared.job.result()
            if changed is not None and len(changed):
                pairs = _repaired_pairs(pairs, self.pos, changed, reach)
        else:
            pairs = _contact_search(self.pos, reach)
        # One order for the pairs however they were found: the pushes are summed in it.
        pairs = _sorted_pairs(pairs, self.n)
        cells = None
        for _ in range(self.params.collision_passes):
            if len(pairs) == 0:
                return
            self._separate_pairs(pairs)
            self._keep_in_bounds()
            cells = _ContactCells(self.pos, reach)
            pairs = cells.pairs_touching(self.pos, _unique_agents(pairs, self.n))
        # From here on agents only go back to where they started the tick. The cells keep
        # the positions of the last pass: exact for every agent not yet put back. A pair of
        # two agents put back (both where they started) may be missed, or found: either way
        # it changes nothing, as neither has moved, so neither is put back for it (and a
        # round that finds only such pairs ends the loop as a round that finds none).
        if cells is None:
            cells = _ContactCells(self.pos, reach)
        for _ in range(REVERT_ROUNDS):
            if len(pairs) == 0:
                return
            stuck = _unique_agents(_pressing(pairs, self.pos, before), self.n)
            moved = self.pos[stuck, 0] != before[stuck, 0]
            moved |= self.pos[stuck, 1] != before[stuck, 1]
            stuck = stuck[moved]
            if len(stuck) == 0:
                return  # the tick started with touching bodies (built by hand); leave them
            self.pos[stuck] = before[stuck]
            pairs = cells.pairs_touching(self.pos, stuck)

    def _separate_pairs(self, pairs: np.ndarray) -> None:
        i, j = pairs[:, 0], pairs[:, 1]
        d = self.pos[j] - self.pos[i]
        dist = np.hypot(d[:, 0], d[:, 1])
        coincident = dist == 0.0
        if np.any(coincident):
            a = i[coincident] * GOLDEN_ANGLE
            d[coincident] = np.column_stack((np.cos(a), np.sin(a)))
            dist[coincident] = 1.0
        gap = (2.0 + PUSH_MARGIN) * self.params.radius
        overlap = gap - np.where(coincident, 0.0, dist)
        # An agent standing still holds its ground (robots brake): a mover that runs into it
        # is moved back the whole way; two movers, or two standing agents, share the push.
        if self.params.hold_ground:
            share_i = push_share(self._moving[i], self._moving[j])
        else:
            share_i = np.full(len(i), 0.5)
        push = d * (overlap / dist)[:, None]
        n = self.n
        for axis in (0, 1):
            # bincount is the fast, deterministic scatter-add (same as np.add.at).
            self.pos[:, axis] += np.bincount(
                j, push[:, axis] * (1.0 - share_i), minlength=n
            ) - np.bincount(i, push[:, axis] * share_i, minlength=n)

    def _push_out_of_obstacles(self, pos: np.ndarray) -> None:
        """Agents inside an obstacle circle move radially onto its rim (O(N * M)); agents
        in a box, out by its nearest side."""
        if len(self.boxes):
            self._push_out_of_boxes(pos)
        if len(self.obstacles) == 0:
            return
        r = self.params.radius
        for cx, cy, cr in self.obstacles:
            d = pos - (cx, cy)
            dist = np.hypot(d[:, 0], d[:, 1])
            inside = np.flatnonzero(dist < cr + r)
            if len(inside) == 0:
                continue
            di, ri = d[inside], dist[inside]
            zero = ri == 0.0
            a = inside[zero] * GOLDEN_ANGLE
            di[zero] = np.column_stack((np.cos(a), np.sin(a)))
            ri[zero] = 1.0
            pos[inside] = (cx, cy) + di * ((cr + (1.0 + PUSH_MARGIN) * r) / ri)[:, None]

    def _push_out_of_boxes(self, pos: np.ndarray) -> None:
        r = (1.0 + PUSH_MARGIN) * self.params.radius
        for x0, y0, x1, y1 in self.boxes:
            inside = np.flatnonzero(
                (pos[:, 0] > x0 - r)
                & (pos[:, 0] < x1 + r)
                & (pos[:, 1] > y0 - r)
                & (pos[:, 1] < y1 + r)
            )
            if len(inside) == 0:
                continue
            p = pos[inside]
            near = np.column_stack((np.clip(p[:, 0], x0, x1), np.clip(p[:, 1], y0, y1)))
            d = p - near
            dist = np.hypot(d[:, 0], d[:, 1])
            # Outside the box but within a radius of it: out along the line to its nearest
            # point; centre inside the box: out through the nearest side.
            out = (dist > 0.0) & (dist < self.params.radius)
            if np.any(out):
                k = inside[out]
                pos[k] = near[out] + d[out] * (r / dist[out])[:, None]
            deep = dist == 0.0
            if np.any(deep):
                k = inside[deep]
                q = pos[k]
                gaps = np.column_stack((q[:, 0] - x0, x1 - q[:, 0], q[:, 1] - y0, y1 - q[:, 1]))
                side = np.argmin(gaps, axis=1)
                q[side == 0, 0] = x0 - r
                q[side == 1, 0] = x1 + r
                q[side == 2, 1] = y0 - r
                q[side == 3, 1] = y1 + r
                pos[k] = q


def box_distance(p: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (N, M) from each point to each box's surface, 0 inside; the nearest
    points (N, M, 2))."""
    lo, hi = boxes[None, :, :2], boxes[None, :, 2:]
    near = np.clip(p[:, None, :], lo, hi)
    d = p[:, None, :] - near
    return np.hypot(d[..., 0], d[..., 1]), near


def _contact_search(pos: np.ndarray, reach: float) -> np.ndarray:
    """The pairs of positions `pos` at most `reach` apart: the tick's first contact search,
    one k-d tree (a copy of `pos`) asked for all its pairs; the later, smaller searches
    use _ContactCells."""
    tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)
    return tree.query_pairs(reach, output_type="ndarray")


def _repaired_pairs(
    pairs: np.ndarray, pos: np.ndarray, changed: np.ndarray, reach: float
) -> np.ndarray:
    """The prepared contact pairs with those of the `changed` agents found again at their
    real positions `pos` (every other agent is where the prepared search had it)."""
    mark = np.zeros(len(pos), dtype=bool)
    mark[changed] = True
    kept = pairs[~(mark[pairs[:, 0]] | mark[pairs[:, 1]])] if len(pairs) else pairs
    found = _ContactCells(pos, reach).pairs_touching(pos, changed)
    return np.concatenate((kept.reshape(-1, 2), found.reshape(-1, 2))).astype(np.intp)


def _sorted_pairs(pairs: np.ndarray, n: int) -> np.ndarray:
    """Pairs (i < j) in ascending (i, j) order."""
    if len(pairs) < 2:
        return pairs
    key = np.sort(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])
    return np.column_stack((key // n, key % n)).astype(np.intp)


@dataclass(eq=False)
class _PreparedMotion:
    """World.prepare_motion's snapshot: the world and the commands it was given, the motion
    they give before collisions, and the helper thread's job that searches its contacts."""

    tick: int
    pos: np.ndarray
    heading: np.ndarray
    obstacles: np.ndarray
    params: WorldParams
    speed_cmd: np.ndarray
    turn_cmd: np.ndarray
    speed: np.ndarray
    moved_heading: np.ndarray
    moved: np.ndarray
    job: Future

    def changed_rows(
        self, world: World, speed_cmd: np.ndarray, turn_cmd: np.ndarray
    ) -> np.ndarray | None:
        """The agents whose commands differ from the prepared ones, or None when the world
        is no longer the one prepared for. Every other agent moves as prepared: the motion
        before collisions is computed agent by agent."""
        if not (
            world.tick == self.tick
            and world.obstacles is self.obstacles
            and world.params is self.params
            and np.array_equal(world.pos, self.pos)
            and np.array_equal(world.heading, self.heading)
        ):
            return None
        speed_cmd = np.asarray(speed_cmd, dtype=np.float64)
        turn_cmd = np.asarray(turn_cmd, dtype=np.float64)
        if speed_cmd.shape != self.speed_cmd.shape or turn_cmd.shape != self.turn_cmd.shape:
            return None
        return np.flatnonzero((speed_cmd != self.speed_cmd) | (turn_cmd != self.turn_cmd))


class _ContactCells:
    """Agents bucketed by square cells just wider than the contact distance `reach`, as one
    sorted array of cell keys: the agents within `reach` of a point are among those of the
    3 x 3 cells around it, which are three runs of consecutive keys. A few hundred searches
    a tick cost a sort of the keys and two binary searches per run, against a k-d tree's
    per-search set-up; the pairs found are exactly the same."""

    def __init__(self, pos: np.ndarray, reach: float) -> None:
        self.reach = reach
        self.inv_cell = 1.0 / (reach * CELL_WIDENING)
        cell = self._cell(pos)
        # Rows of cells are this far apart in key space; a cell's key is row * stride +
        # column + 1, so the three cells of a row around a column are consecutive keys.
        # (Any stride gives a superset of the pairs; a row wider than the field keeps the
        # runs short.)
        self.stride = int(cell[:, 1].max(initial=0)) + 4
        key = cell[:, 0] * self.stride + cell[:, 1] + 1
        # Any order of equal keys will do: the pairs are sorted at the end.
        self.order = np.argsort(key)
        self.keys = key[self.order]

    def _cell(self, pos: np.ndarray) -> np.ndarray:
        # Clipped so that a position far outside any field cannot overflow the keys.
        return np.floor(np.clip(pos * self.inv_cell, -1e9, 1e9)).astype(np.int64)

    def pairs_touching(self, pos: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """Unique pairs (i < j), at least one of them in `agents`, at most `reach` apart at
        `pos`, among agents still where they were when the cells were made (see above)."""
        a, b = self._near(pos, agents)
        n = len(pos)
        d = take_rows(pos, b) - take_rows(pos, a)
        touching = (a != b) & (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= self.reach**2)
        lo, hi = np.minimum(a, b)[touching], np.maximum(a, b)[touching]
        key = np.unique(lo * n + hi)
        return np.column_stack((key // n, key % n))

    def _near(self, pos: np.ndarray, agents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs (agent, agent of a neighbouring cell)."""
        cell = self._cell(take_rows(pos, agents))
        row_start = cell[:, 0] * self.stride + cell[:, 1]  # key of the cell below-left
        first = np.concatenate((row_start - self.stride, row_start, row_start + self.stride))
        asker = np.concatenate((agents, agents, agents))
        # Sorted, the searches walk the keys once (numpy's searchsorted is several times
        # faster for sorted needles).
        by_key = np.argsort(first)
        first, asker = first[by_key], asker[by_key]
        lo = np.searchsorted(self.keys, first, "left")
        hi = np.searchsorted(self.keys, first + 2, "right")
        counts = hi - lo
        total = int(counts.sum())
        offset = np.repeat(lo - (np.cumsum(counts) - counts), counts)
        return np.repeat(asker, counts), self.order[np.arange(total) + offset]
