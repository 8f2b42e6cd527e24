"""Compiled kernels against the numpy code they stand for (docs/execution.md, "Compiled
kernels"): the same answers on many random inputs, edge cases included."""

from __future__ import annotations

import numpy as np
import pytest

from hitabc.runtime.ranking import rank_closest, rank_numpy
from hitabc.runtime.spatial import TIE_DECIMALS, tie_key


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
