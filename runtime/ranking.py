"""Closest agents by brute force, compiled: each querier against every candidate sharing its
scope key, ranked by (distance rounded to TIE_DECIMALS, lower index), the first `ranks` kept.
The numpy form (rank_numpy, kept as the reference the tests compare with) builds every
(querier, candidate) pair and sorts them all; the kernel walks each querier's candidates
once and keeps its best few, so a tick of a small team or of a batch of small teams ranks
every querier in one call (docs/execution.md, "Compiled kernels")."""

from __future__ import annotations

import math

import numpy as np

from hitabc.runtime.jit import kernel
from hitabc.runtime.spatial import TIE_DECIMALS, tie_key

#: 10 ** TIE_DECIMALS, the factor np.round multiplies by before rounding to an integer.
_TIE_SCALE = 10.0**TIE_DECIMALS
#: One rounding step of a tie key.
_STEP = 10.0**-TIE_DECIMALS


@kernel
def _rank(  # pragma: no cover - compiled (tests/test_kernels.py runs it against rank_numpy)
    q: np.ndarray,
    qkey: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    sorted_cand: np.ndarray,
    pos: np.ndarray,
    size: np.ndarray,
    toroidal: bool,
    out: np.ndarray,
) -> None:
    ranks = out.shape[1]
    best = np.empty(ranks)
    for r in range(len(q)):
        me = q[r]
        found = 0
        for c in range(lo[r], hi[r]):
            cand = sorted_cand[c]
            if cand == me:
                continue
            dx = pos[cand, 0] - pos[me, 0]
            dy = pos[cand, 1] - pos[me, 1]
            if toroidal:
                dx = dx - size[0] * np.rint(dx / size[0])
                dy = dy - size[1] * np.rint(dy / size[1])
            if found == ranks:
                # A candidate farther than the last kept one's key plus a rounding step has
                # a larger key (a key is its distance to within half a step): skipped
                # before its distance is computed. The margin covers the rounding of the
                # squares, so nothing that could be kept is skipped.
                reach = (best[ranks - 1] + _STEP) * (1.0 + 1e-9)
                if dx * dx + dy * dy > reach * reach:
                    continue
            # tie_key: np.round(d, TIE_DECIMALS) multiplies, rounds half to even, divides.
            key = np.rint(math.hypot(dx, dy) * _TIE_SCALE) / _TIE_SCALE
            # Candidates come in ascending index: a later one displaces only a strictly
            # nearer one, which is the (key, index) order.
            at = found
            while at > 0 and key < best[at - 1]:
                at -= 1
            if at >= ranks:
                continue
            for s in range(min(found, ranks - 1), at, -1):  # the farther ones move down
                best[s] = best[s - 1]
                out[r, s] = out[r, s - 1]
            best[at] = key
            out[r, at] = cand
            found = min(found + 1, ranks)


def rank_closest(
    q: np.ndarray,
    key: np.ndarray,
    sorted_key: np.ndarray,
    sorted_cand: np.ndarray,
    pos: np.ndarray,
    ranks: int,
    size: tuple[float, float] | None = None,
) -> np.ndarray:
    """(len(q), ranks): for each querier q, the candidates with its key (sorted_cand, by
    sorted_key then index) nearest first by (tie_key(distance), index), itself left out;
    -1 where it has fewer. `size` (width, height) measures the short way round a torus."""
    qkey = key[q]
    lo = np.searchsorted(sorted_key, qkey, side="left")
    hi = np.searchsorted(sorted_key, qkey, side="right")
    out = np.full((len(q), ranks), -1, dtype=np.int64)
    side = np.array(size if size is not None else (1.0, 1.0), dtype=np.float64)
    _rank(
        np.ascontiguousarray(q, dtype=np.int64),
        qkey,
        lo,
        hi,
        np.ascontiguousarray(sorted_cand, dtype=np.int64),
        np.ascontiguousarray(pos, dtype=np.float64),
        side,
        size is not None,
        out,
    )
    return out


def rank_numpy(
    q: np.ndarray,
    key: np.ndarray,
    sorted_key: np.ndarray,
    sorted_cand: np.ndarray,
    pos: np.ndarray,
    ranks: int,
    size: tuple[float, float] | None = None,
) -> np.ndarray:
    """rank_closest by numpy array operations: every (querier, candidate) pair, then one
    lexicographic sort (the reference for the kernel)."""
    lo = np.searchsorted(sorted_key, key[q], side="left")
    hi = np.searchsorted(sorted_key, key[q], side="right")
    sizes = hi - lo
    row = np.repeat(np.arange(len(q)), sizes)
    within = np.arange(len(row)) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    cand = sorted_cand[np.repeat(lo, sizes) + within]
    keep = cand != q[row]
    row, cand = row[keep], cand[keep]
    d = pos[cand] - pos[q[row]]
    if size is not None:
        side = np.array(size, dtype=np.float64)
        d = d - side * np.round(d / side)
    order = np.lexsort((cand, tie_key(np.hypot(d[:, 0], d[:, 1])), row))
    row, cand = row[order], cand[order]
    counts = np.bincount(row, minlength=len(q))
    place = np.arange(len(row)) - np.repeat(np.cumsum(counts) - counts, counts)
    out = np.full((len(q), ranks), -1, dtype=np.int64)
    first = place < ranks
    out[row[first], place[first]] = cand[first]
    return out
