"""Nearest-neighbour searches of the runtime: pykdtree trees of agent positions (or positions
lifted along a third axis, see World.lifted), k-nearest queries shared with one helper
thread, and exact (distance, lower index) ranking under ties."""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from pykdtree.kdtree import KDTree

from hitabc.runtime.jit import KERNEL_MIN_AGENTS, kernel

#: Distances are ranked after rounding to this many decimals (see tie_key).
TIE_DECIMALS = 9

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


def take_rows(a: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """a[idx] for an integer index array (never a mask): the same rows, copied by np.take,
    which this numpy (2.4) runs about ten times faster than fancy indexing of a 2-D array
    (8 us against 90 us for 10k rows of two floats)."""
    return np.take(a, idx, axis=0)


_helper: tuple[int, ThreadPoolExecutor] | None = None


def _helper_thread() -> ThreadPoolExecutor | None:
    """The one helper thread of this process (a new one after a fork); None on one core."""
    global _helper
    if (os.cpu_count() or 1) < 2:
        return None
    if _helper is None or _helper[0] != os.getpid():
        pool = ThreadPoolExecutor(
            1, thread_name_prefix="hitabc-query", initializer=_one_openmp_thread
        )
        _helper = (os.getpid(), pool)
    return _helper[1]


def _one_openmp_thread() -> None:
    """Hold pykdtree's own OpenMP runtime (the libgomp its wheel bundles; every OpenMP
    runtime when it has none of its own) to one thread in the calling thread, through
    threadpoolctl. Large queries are shared with this module's helper thread instead
    (query_knn), which balances itself when the other core is busy, and an OpenMP thread
    left spinning after a query would take the core the helper needs for the contact
    search. OpenMP keeps this setting per thread: the main thread sets it when this module
    loads, the helper thread when it starts."""
    from threadpoolctl import ThreadpoolController

    openmp = ThreadpoolController().select(user_api="openmp")
    own = [c.filepath for c in openmp.lib_controllers if "pykdtree" in c.filepath]
    (ThreadpoolController().select(filepath=own) if own else openmp).limit(limits=1)


_one_openmp_thread()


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

    def rows(lo: int, hi: int) -> None:
        dist[lo:hi], index[lo:hi] = tree.query(points[lo:hi], k, bound)

    shared_with_helper(helper, m, rows)
    return dist, index


def shared_with_helper(
    helper: ThreadPoolExecutor, m: int, rows: Callable[[int, int], None]
) -> None:
    """rows(lo, hi) over SPLIT_CHUNKS chunks of range(m), taken one at a time from a shared
    counter by this thread and the helper thread (each chunk's rows independent of the
    others'); returns when all are done."""
    cuts = np.linspace(0, m, SPLIT_CHUNKS + 1).astype(np.int64).tolist()
    chunks = iter(range(SPLIT_CHUNKS))
    lock = threading.Lock()

    def work() -> None:
        while True:
            with lock:
                c = next(chunks, None)
            if c is None:
                return
            rows(cuts[c], cuts[c + 1])

    job = helper.submit(work)
    try:
        work()
    finally:
        # A helper that has not started yet finds nothing left: no need to wait for it.
        if not job.cancel():
            job.result()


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


def query_order(
    made: tuple[int, np.ndarray] | None, points: np.ndarray, tick: int
) -> tuple[int, np.ndarray] | None:
    """The order of a world's shared query as (tick made, spatial_order(points)): `made`
    while it is younger than KNN_ORDER_TICKS ticks, as agents move little in between, else
    made anew; None below KNN_ORDER_MIN points (speed only)."""
    if len(points) < KNN_ORDER_MIN:
        return None
    if made is None or len(made[1]) != len(points) or tick - made[0] >= KNN_ORDER_TICKS:
        made = (tick, spatial_order(points))
    return made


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
    rows = tied[:, None]  # the same permutation as take_along_axis, without its wrapper
    for a in (index, dist, key):
        a[tied] = a[rows, order]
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


#: The shared query of a world (or a batch) with at least this many agents runs on a grid of
#: cells (grid_knn) instead of a tree (speed only: the same rows). The grid is the cheaper
#: from a few dozen points up: 45 against 50 us at 48 points, 0.59 against 1.25 ms at 2,000,
#: 0.64 against 1.36 ms for a batch of 20 episodes of 102 (the tree's build, order and
#: tie sorting included); smaller worlds do not load the compiled kernels.
GRID_KNN_MIN = KERNEL_MIN_AGENTS

#: Cells of grid_knn per point (about two points a cell).
GRID_CELLS_PER_POINT = 0.5

#: grid_knn gives up (the tree answers) when a cell holds more points than this: agents
#: piled up in a few cells would make its search quadratic.
GRID_MAX_PER_CELL = 64

#: A ring of cells can be skipped when it lies this much beyond the k-th distance: far
#: more than the rounding of tie_key, so nothing beyond it can tie with the k-th.
_GRID_MARGIN = 1e-7

#: tie_key as np.round computes it: times 10**TIE_DECIMALS, rint, divided back.
_TIE_SCALE = 10.0**TIE_DECIMALS


def grid_knn(
    points: np.ndarray, k: int, least: int | None = None, key: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray] | None:
    """nearest_by_index(PointIndex(points), points, k) of 2-D points, row for row, bit for
    bit: each point's k nearest points (itself included), by tie_key of the distance and
    then the lower index; -1 and inf where there are fewer than k points. The points are
    binned into square cells (row after row, each cell's points by index) and each point
    searches rings of cells around its own until the next ring lies beyond its k-th
    distance. With `key` (one integer >= 0 per point: a batch's episodes), a point finds
    only points of its own key, as the bounded query of points lifted by key does
    (World.lifted): each key has cells of its own, over its own points' extent. None when
    there are fewer than `least` (default GRID_KNN_MIN) points, or they are not finite or
    too piled up for cells."""
    n = len(points)
    if n == 0 or k < 1 or n < (GRID_KNN_MIN if least is None else least):
        return None
    x = np.ascontiguousarray(points[:, 0])
    y = np.ascontiguousarray(points[:, 1])
    corners = np.array([x.min(), y.min(), x.max(), y.max()])
    if not np.isfinite(corners).all():
        return None
    group = np.zeros(n, dtype=np.int64) if key is None else np.ascontiguousarray(key, np.int64)
    layout = _grid_layout(x, y, group, int(group.max()) + 1, GRID_CELLS_PER_POINT)
    start, members = _grid_bins(x, y, group, *layout)
    if np.max(np.diff(start)) > GRID_MAX_PER_CELL:
        return None
    x, y = x[members], y[members]  # cell after cell, as the search reads them
    index = np.empty((n, k), dtype=np.int64)
    dist = np.empty((n, k))
    # Beyond the rounding of tie_key, and of binning coordinates of this size.
    margin = _GRID_MARGIN + 1e-9 * float(np.max(np.abs(corners)))
    grid = (x, y, group, layout, margin, start, members, index, dist)
    helper = _helper_thread() if n >= SPLIT_QUERY_MIN else None
    if helper is None:
        _grid_rows(*grid, 0, n)
    else:
        shared_with_helper(helper, n, lambda lo, hi: _grid_rows(*grid, lo, hi))
    return index, dist


@kernel
def _grid_layout(
    x: np.ndarray, y: np.ndarray, group: np.ndarray, n_keys: int, per_point: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Each key's cells (x0, y0, side, nx, ny, base): square cells of side `side` over its
    points' extent from (x0, y0), nx by ny of them, about `per_point` cells a point (at most
    4 a point and 16 more); they are cells base .. base + nx * ny - 1 of all (base has one
    more entry: the count of all cells)."""
    x0, y0 = np.full(n_keys, np.inf), np.full(n_keys, np.inf)
    x1, y1 = np.full(n_keys, -np.inf), np.full(n_keys, -np.inf)
    count = np.zeros(n_keys, dtype=np.int64)
    for i in range(len(x)):
        g = group[i]
        x0[g], y0[g] = min(x0[g], x[i]), min(y0[g], y[i])
        x1[g], y1[g] = max(x1[g], x[i]), max(y1[g], y[i])
        count[g] += 1
    side = np.ones(n_keys)
    nx, ny = np.ones(n_keys, dtype=np.int64), np.ones(n_keys, dtype=np.int64)
    base = np.zeros(n_keys + 1, dtype=np.int64)
    for g in range(n_keys):
        if count[g] == 0:
            x0[g] = y0[g] = 0.0
        else:
            w, h = max(x1[g] - x0[g], 1e-300), max(y1[g] - y0[g], 1e-300)
            cells = per_point * count[g]
            s = max(math.sqrt(w * h / cells), max(w, h) / cells)
            while (int(w / s) + 1) * (int(h / s) + 1) > 4 * count[g] + 16:
                s *= 2.0
            side[g], nx[g], ny[g] = s, int(w / s) + 1, int(h / s) + 1
        base[g + 1] = base[g] + nx[g] * ny[g]
    return x0, y0, side, nx, ny, base


@kernel
def _grid_bins(
    x: np.ndarray,
    y: np.ndarray,
    group: np.ndarray,
    gx0: np.ndarray,
    gy0: np.ndarray,
    gside: np.ndarray,
    gnx: np.ndarray,
    gny: np.ndarray,
    gbase: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(start (cells + 1,), members (n,)): the points in cell c of key g (row cy, column cx
    of its cells, c = gbase[g] + cy * nx + cx) are members[start[c]:start[c + 1]], in
    increasing index."""
    n = len(x)
    cell = np.empty(n, dtype=np.int64)
    start = np.zeros(gbase[-1] + 1, dtype=np.int64)
    for i in range(n):
        g = group[i]
        cx = min(max(int((x[i] - gx0[g]) / gside[g]), 0), gnx[g] - 1)
        cy = min(max(int((y[i] - gy0[g]) / gside[g]), 0), gny[g] - 1)
        cell[i] = gbase[g] + cy * gnx[g] + cx
        start[cell[i] + 1] += 1
    for c in range(gbase[-1]):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    members = np.empty(n, dtype=np.int64)
    for i in range(n):
        members[fill[cell[i]]] = i
        fill[cell[i]] += 1
    return start, members


@kernel
def _keep_nearer(
    keys: np.ndarray, row: np.ndarray, drow: np.ndarray, filled: int, j: int, square: float
) -> int:  # pragma: no cover - compiled
    """Put point j, at squared distance `square`, into the row of the `filled` nearest so
    far (keys, row, drow: tie keys, indices, distances, in (tie_key, index) order), unless
    the row is full and j comes after its last; the row's new count."""
    k = len(row)
    d = math.sqrt(square)
    key = np.rint(d * _TIE_SCALE) / _TIE_SCALE
    if filled == k and (key, j) > (keys[k - 1], row[k - 1]):
        return filled
    at = min(filled, k - 1)
    while at > 0 and (keys[at - 1], row[at - 1]) > (key, j):
        keys[at], row[at], drow[at] = keys[at - 1], row[at - 1], drow[at - 1]
        at -= 1
    keys[at], row[at], drow[at] = key, j, d
    return min(filled + 1, k)


@kernel
def _grid_rows(
    x: np.ndarray,
    y: np.ndarray,
    group: np.ndarray,
    layout: tuple[np.ndarray, ...],
    margin: float,
    start: np.ndarray,
    members: np.ndarray,
    index: np.ndarray,
    dist: np.ndarray,
    lo: int,
    hi: int,
) -> None:
    """grid_knn's rows of the points members[lo:hi], each kept in (tie_key, index) order;
    layout is _grid_layout's."""
    gx0, gy0, gside, gnx, gny, gbase = layout
    k = index.shape[1]
    keys, row, drow = np.empty(k), np.empty(k, dtype=np.int64), np.empty(k)
    for p in range(lo, hi):
        i = members[p]
        xi, yi = x[p], y[p]
        g = group[i]  # i's key, and its cells
        x0, y0, side, nx, ny, base = gx0[g], gy0[g], gside[g], gnx[g], gny[g], gbase[g]
        cx = min(max(int((xi - x0) / side), 0), nx - 1)
        cy = min(max(int((yi - y0) / side), 0), ny - 1)
        filled, r, beyond = 0, 0, math.inf
        while True:
            for gy in range(max(cy - r, 0), min(cy + r, ny - 1) + 1):
                # The ring's cells in this row: the whole row at its top and bottom, else its
                # two ends; the points of consecutive cells are consecutive in members.
                edge = gy == cy - r or gy == cy + r
                for end in range(1 if edge else 2):
                    a = max(cx - r, 0) if edge else (cx - r if end == 0 else cx + r)
                    b = min(cx + r, nx - 1) if edge else a
                    if a < 0 or b >= nx:
                        continue
                    for q in range(start[base + gy * nx + a], start[base + gy * nx + b + 1]):
                        dx, dy = x[q] - xi, y[q] - yi
                        square = dx * dx + dy * dy
                        if square > beyond:
                            continue
                        filled = _keep_nearer(keys, row, drow, filled, members[q], square)
                        if filled == k:
                            beyond = (drow[k - 1] + margin) ** 2
            reach = min(
                xi - (x0 + (cx - r) * side) if cx - r > 0 else math.inf,
                x0 + (cx + r + 1) * side - xi if cx + r < nx - 1 else math.inf,
                yi - (y0 + (cy - r) * side) if cy - r > 0 else math.inf,
                y0 + (cy + r + 1) * side - yi if cy + r < ny - 1 else math.inf,
            )
            # reach: how far every cell outside rings 0..r is (inf: none is left).
            if reach == math.inf or (filled == k and reach > drow[k - 1] + margin):
                break
            r += 1
        index[i, :filled], dist[i, :filled] = row[:filled], drow[:filled]
        index[i, filled:], dist[i, filled:] = -1, math.inf
