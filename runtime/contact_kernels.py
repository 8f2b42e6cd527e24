"""Compiled kernels of the collision resolver (runtime/contacts.py): the contact cells and
their touching-pair searches, the pushes of a relaxation pass and the rounds that put jammed
agents back, each a loop over agents and pairs in one call instead of a few dozen small
numpy calls. They compute exactly what the numpy code of runtime/contacts.py computes (the
reference: tests/test_kernels.py compares them on many random worlds): the same cell keys,
the same pairs in the same sorted order, and the pushes by the same floating-point
operations in the same order (each agent's pushes summed onto 0.0 in pair order, as
np.bincount sums them, then added to its position).

Arrays: positions (N, 2) float64, C order; pairs (M, 2) int64, i < j; `episode` the int64
episode of each agent, or NO_EPISODE (empty) for a world of one episode."""

from __future__ import annotations

import math

import numpy as np

from hitabc.runtime.jit import kernel

#: The `episode` argument of a world of one episode.
NO_EPISODE = np.zeros(0, dtype=np.int64)
#: The `unit` argument of separate_kernel when no pair is known to be coincident.
NO_UNIT = np.zeros((0, 2), dtype=np.float64)


@kernel
def _cell(x: float, inv_cell: float) -> int:
    """np.floor(np.clip(x * inv_cell, -1e9, 1e9)) as an integer (_ContactCells._cell)."""
    v = x * inv_cell
    if v < -1e9:
        v = -1e9
    elif v > 1e9:
        v = 1e9
    return math.floor(v)


@kernel
def build_cells(
    pos: np.ndarray, inv_cell: float, episode: np.ndarray
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(order, sorted keys, stride, shift) of _ContactCells(pos, ...): the agents in the
    order of their cell keys, and the numbers that make a key of a cell."""
    n = pos.shape[0]
    c0 = np.empty(n, dtype=np.int64)
    c1 = np.empty(n, dtype=np.int64)
    for a in range(n):
        c0[a] = _cell(pos[a, 0], inv_cell)
        c1[a] = _cell(pos[a, 1], inv_cell)
    shift = 0
    if len(episode) and n:
        shift = c0.max() + 8
        for a in range(n):
            c0[a] += episode[a] * shift
    stride = 0
    for a in range(n):
        stride = max(stride, c1[a])
    stride += 4
    key = c0 * stride + c1 + 1
    order = _order_of(key)
    return order, key[order], stride, shift


@kernel
def _order_of(key: np.ndarray) -> np.ndarray:
    """A permutation that sorts the integers `key` (np.argsort(key, kind="stable")): a
    radix sort of key - min(key), 11 bits a pass, two or three passes for the cells of a
    field (a quicksort costs several times more at 100k agents)."""
    n = len(key)
    order = np.arange(n)
    if n < 2:
        return order
    low = key.min()
    span = key.max() - low
    vals = key - low
    other, other_vals = np.empty(n, dtype=np.int64), np.empty(n, dtype=np.int64)
    bits = 0
    while span >> bits:
        count = np.zeros(2049, dtype=np.int64)
        for k in range(n):
            count[((vals[k] >> bits) & 2047) + 1] += 1
        for d in range(2048):
            count[d + 1] += count[d]
        for k in range(n):
            d = (vals[k] >> bits) & 2047
            other[count[d]] = order[k]
            other_vals[count[d]] = vals[k]
            count[d] += 1
        order, other = other, order
        vals, other_vals = other_vals, vals
        bits += 11
    return order


@kernel
def _first_at_least(keys: np.ndarray, v: int) -> int:
    """np.searchsorted(keys, v, "left")."""
    lo, hi = 0, len(keys)
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def _first_above(keys: np.ndarray, v: int) -> int:
    """np.searchsorted(keys, v, "right")."""
    lo, hi = 0, len(keys)
    while lo < hi:
        mid = (lo + hi) >> 1
        if keys[mid] <= v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@kernel
def _grown(buf: np.ndarray, m: int) -> np.ndarray:
    """buf with room for more than m values (its first m kept)."""
    if m < len(buf):
        return buf
    bigger = np.empty(2 * len(buf) + 16, dtype=np.int64)
    bigger[:m] = buf[:m]
    return bigger


@kernel
def _as_pairs(key: np.ndarray, n: int) -> np.ndarray:
    """Pair keys lo * n + hi as rows (lo, hi)."""
    out = np.empty((len(key), 2), dtype=np.int64)
    for k in range(len(key)):
        out[k, 0] = key[k] // n
        out[k, 1] = key[k] % n
    return out


@kernel
def touching_pairs(
    pos: np.ndarray,
    agents: np.ndarray,
    order: np.ndarray,
    keys: np.ndarray,
    stride: int,
    shift: int,
    inv_cell: float,
    reach2: float,
    episode: np.ndarray,
    only_above: bool,
) -> np.ndarray:
    """_ContactCells.pairs_touching(pos, agents) of the cells (order, keys, stride, shift):
    the unique pairs (i < j), one of them in `agents`, at most sqrt(reach2) apart at `pos`,
    in ascending order. only_above: every agent asks, so each pair is taken from its
    lower agent only (no duplicates to remove)."""
    n = pos.shape[0]
    batched = len(episode) > 0
    buf = np.empty(4 * len(agents) + 16, dtype=np.int64)
    m = 0
    for a in agents:
        c0 = _cell(pos[a, 0], inv_cell)
        if batched:
            c0 += episode[a] * shift
        row = c0 * stride + _cell(pos[a, 1], inv_cell)  # the key of the cell below-left
        for dr in range(-1, 2):
            first = row + dr * stride
            hi = _first_above(keys, first + 2)
            for k in range(_first_at_least(keys, first), hi):
                b = order[k]
                if b == a or (only_above and b < a):
                    continue
                d0 = pos[b, 0] - pos[a, 0]
                d1 = pos[b, 1] - pos[a, 1]
                if d0 * d0 + d1 * d1 <= reach2 and (not batched or episode[a] == episode[b]):
                    buf = _grown(buf, m)
                    buf[m] = min(a, b) * n + max(a, b)
                    m += 1
    return _as_pairs(np.sort(buf[:m]) if only_above else np.unique(buf[:m]), n)


@kernel
def all_touching_pairs(
    pos: np.ndarray, inv_cell: float, reach2: float, episode: np.ndarray
) -> np.ndarray:
    """Every pair (i < j) at most sqrt(reach2) apart (of one episode), in ascending order:
    the first contact search of a tick by the cells, the pairs of cKDTree.query_pairs.
    The agents are walked in the order of their cells, each against the agents after it
    in its cell, in the next cell of its row and in the three cells of the next row, whose
    runs of keys only move forward (no binary searches): each pair is met once."""
    order, keys, stride, shift = build_cells(pos, inv_cell, episode)
    n = len(order)
    batched = len(episode) > 0
    x, y = np.empty(n), np.empty(n)
    for s in range(n):
        x[s], y[s] = pos[order[s], 0], pos[order[s], 1]
    buf = np.empty(2 * n + 16, dtype=np.int64)
    m = 0
    same_end, up_start, up_end = 0, 0, 0
    for s in range(n):
        key = keys[s]
        while same_end < n and keys[same_end] <= key + 1:
            same_end += 1
        while up_start < n and keys[up_start] < key + stride - 1:
            up_start += 1
        up_end = max(up_end, up_start)
        while up_end < n and keys[up_end] <= key + stride + 1:
            up_end += 1
        a = order[s]
        for t in range(s + 1, same_end + up_end - up_start):
            u = t if t < same_end else t - same_end + up_start
            b = order[u]
            d0, d1 = x[u] - x[s], y[u] - y[s]
            if d0 * d0 + d1 * d1 <= reach2 and (not batched or episode[a] == episode[b]):
                buf = _grown(buf, m)
                buf[m] = min(a, b) * n + max(a, b)
                m += 1
    return _sorted_pair_keys(buf[:m], n)


@kernel
def _sorted_pair_keys(key: np.ndarray, n: int) -> np.ndarray:
    """Distinct pair keys lo * n + hi as rows (lo, hi), ascending: bucketed by lo, each
    bucket's few hi sorted by insertion."""
    start = np.zeros(n + 1, dtype=np.int64)
    for k in range(len(key)):
        start[key[k] // n + 1] += 1
    for a in range(n):
        start[a + 1] += start[a]
    out = np.empty((len(key), 2), dtype=np.int64)
    fill = start[:n].copy()
    for k in range(len(key)):
        lo = key[k] // n
        out[fill[lo], 0] = lo
        out[fill[lo], 1] = key[k] % n
        fill[lo] += 1
    for a in range(n):
        for t in range(start[a] + 1, start[a + 1]):
            hi = out[t, 1]
            u = t
            while u > start[a] and out[u - 1, 1] > hi:
                out[u, 1] = out[u - 1, 1]
                u -= 1
            out[u, 1] = hi
    return out


@kernel
def separate_kernel(
    pos: np.ndarray,
    pairs: np.ndarray,
    moving: np.ndarray,
    hold_ground: bool,
    gap: float,
    unit: np.ndarray,
) -> int:
    """contacts.separate_pairs: push every pair apart to `gap`, in place. `unit` holds the
    push directions (cos, sin of i * GOLDEN_ANGLE, computed by numpy) of the coincident
    pairs in pair order; when their number is not len(unit), nothing is moved and it is
    returned, so the caller can compute them and call again."""
    m, n = pairs.shape[0], pos.shape[0]
    coincident = 0
    for k in range(m):
        i, j = pairs[k, 0], pairs[k, 1]
        if pos[j, 0] - pos[i, 0] == 0.0 and pos[j, 1] - pos[i, 1] == 0.0:
            coincident += 1
    if coincident != unit.shape[0]:
        return coincident
    # np.bincount(j, w_j) - np.bincount(i, w_i) per axis: sums in pair order onto 0.0.
    to_j = np.zeros((2, n))
    to_i = np.zeros((2, n))
    c = 0
    for k in range(m):
        i, j = pairs[k, 0], pairs[k, 1]
        d0 = pos[j, 0] - pos[i, 0]
        d1 = pos[j, 1] - pos[i, 1]
        if d0 == 0.0 and d1 == 0.0:
            d0, d1 = unit[c, 0], unit[c, 1]
            c += 1
            scale = (gap - 0.0) / 1.0
        else:
            dist = math.hypot(d0, d1)
            scale = (gap - dist) / dist
        share = 0.5
        if hold_ground and moving[i] != moving[j]:
            share = 1.0 if moving[i] else 0.0
        p0, p1 = d0 * scale, d1 * scale
        to_j[0, j] += p0 * (1.0 - share)
        to_i[0, i] += p0 * share
        to_j[1, j] += p1 * (1.0 - share)
        to_i[1, i] += p1 * share
    for axis in range(2):
        for a in range(n):
            pos[a, axis] += to_j[axis, a] - to_i[axis, a]
    return 0


@kernel
def _pressing_mask(pairs: np.ndarray, pos: np.ndarray, before: np.ndarray) -> np.ndarray:
    """contacts._pressing as a mask over the agents."""
    mask = np.zeros(pos.shape[0], dtype=np.bool_)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        nx = before[j, 0] - before[i, 0]
        ny = before[j, 1] - before[i, 1]
        closing_i = (pos[i, 0] - before[i, 0]) * nx + (pos[i, 1] - before[i, 1]) * ny
        closing_j = -((pos[j, 0] - before[j, 0]) * nx + (pos[j, 1] - before[j, 1]) * ny)
        if closing_i >= closing_j:
            mask[i] = True
        if closing_j >= closing_i:
            mask[j] = True
    return mask


@kernel
def _agents_of(pairs: np.ndarray, n: int) -> np.ndarray:
    """np.unique(pairs): the agents of the pairs, ascending."""
    seen = np.zeros(n, dtype=np.bool_)
    for k in range(pairs.shape[0]):
        seen[pairs[k, 0]] = True
        seen[pairs[k, 1]] = True
    return np.flatnonzero(seen)


@kernel
def settle_kernel(
    pos: np.ndarray,
    before: np.ndarray,
    pairs: np.ndarray,
    inv_cell: float,
    reach2: float,
    episode: np.ndarray,
    recheck: bool,
    rounds: int,
) -> np.ndarray:
    """The end of a relaxation pass and what follows it in resolve_collisions: contact
    cells of `pos`; with `recheck`, the pairs touching now of the agents of `pairs` (the
    pass's re-check); then up to `rounds` rounds of putting the pressing agents of the
    touching pairs back where they were `before`, in place. Returns the last pairs found."""
    n = pos.shape[0]
    order, keys, stride, shift = build_cells(pos, inv_cell, episode)
    if recheck:
        agents = _agents_of(pairs, n)
        pairs = touching_pairs(
            pos, agents, order, keys, stride, shift, inv_cell, reach2, episode, False
        )
    for _ in range(rounds):
        if len(pairs) == 0:
            break
        mask = _pressing_mask(pairs, pos, before)
        for a in range(n):
            if mask[a] and pos[a, 0] == before[a, 0] and pos[a, 1] == before[a, 1]:
                mask[a] = False
        stuck = np.flatnonzero(mask)
        if len(stuck) == 0:
            break  # the tick started with touching bodies (built by hand); leave them
        for k in range(len(stuck)):
            pos[stuck[k], 0] = before[stuck[k], 0]
            pos[stuck[k], 1] = before[stuck[k], 1]
        pairs = touching_pairs(
            pos, stuck, order, keys, stride, shift, inv_cell, reach2, episode, False
        )
    return pairs
