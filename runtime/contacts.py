"""Collisions of the runtime: the touching pairs of a tick (a k-d tree search, then square
cells for the later, smaller searches), the pushes that separate them, and putting back the
agents still jammed after the relaxation passes.

resolve_collisions runs them as a few compiled calls (runtime/contact_kernels.py);
resolve_collisions_numpy, separate_pairs, _ContactCells and _pressing are the same steps in
numpy, the reference the kernels are tested against (tests/test_kernels.py), and the path
of a world whose arrays are not in the layout the kernels take."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial import cKDTree

from hitabc.runtime.contact_kernels import (
    NO_EPISODE,
    NO_UNIT,
    all_touching_pairs,
    separate_kernel,
    settle_kernel,
)
from hitabc.runtime.jit import KERNEL_MIN_AGENTS
from hitabc.runtime.spatial import take_rows

if TYPE_CHECKING:
    from hitabc.runtime.world import World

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

#: Pushes separate a pair to (2 + PUSH_MARGIN) * radius, not just 2 * radius: an agent with
#: several contacts gets partly cancelling pushes, and the margin absorbs that residue, so
#: a typical tick settles in one or two passes instead of creeping toward contact.
PUSH_MARGIN = 0.02


def push_share(moving_i: np.ndarray, moving_j: np.ndarray) -> np.ndarray:
    """The part of a touching pair's overlap that agent i is pushed back (j takes the rest):
    all of it for a mover against a standing agent, half when both move or neither does."""
    return np.where(moving_i == moving_j, 0.5, np.where(moving_i, 1.0, 0.0))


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


def resolve_collisions(world: World, before: np.ndarray) -> None:
    """Relaxation passes push every touching pair apart symmetrically, which lets agents
    slide past each other. In a jam the passes cannot keep up; agents still touching
    after them are put back where they started the tick (a clean state), repeatedly,
    until no pair touches: a blocked agent simply does not move this tick. The steps of
    resolve_collisions_numpy, each pass and the rounds after the last one a compiled call."""
    if world.n < 2:
        return
    pos = world.pos
    layout = _kernel_layout(pos) and _kernel_layout(before) and _kernel_layout(world._moving)
    if world.n < KERNEL_MIN_AGENTS or not layout:
        resolve_collisions_numpy(world, before)
        return
    reach = 2.0 * world.params.radius
    episode = _episodes(world.episode)
    pairs = contact_search(world.pos, reach, world.episode)
    inv_cell = 1.0 / (reach * CELL_WIDENING)
    passes = world.params.collision_passes
    for p in range(passes):
        if len(pairs) == 0:
            return
        _separate(world, pairs)
        world._keep_in_bounds()
        rounds = REVERT_ROUNDS if p == passes - 1 else 0
        pairs = settle_kernel(world.pos, before, pairs, inv_cell, reach**2, episode, True, rounds)
    if passes == 0:
        settle_kernel(world.pos, before, pairs, inv_cell, reach**2, episode, False, REVERT_ROUNDS)


def _kernel_layout(a: np.ndarray) -> bool:
    """An array as the kernels take it (one compiled version each): C order, and float64
    positions or bool flags."""
    return a.flags.c_contiguous and a.dtype in (np.float64, np.bool_)


def _episodes(episode: np.ndarray | None) -> np.ndarray:
    return NO_EPISODE if episode is None else np.ascontiguousarray(episode, dtype=np.int64)


def _separate(world: World, pairs: np.ndarray) -> None:
    """separate_pairs(world, pairs) by its kernel; the push directions of coincident pairs
    are numpy's cos and sin, as in separate_pairs."""
    gap = (2.0 + PUSH_MARGIN) * world.params.radius
    hold, moving = world.params.hold_ground, world._moving
    if separate_kernel(world.pos, pairs, moving, hold, gap, NO_UNIT) == 0:
        return
    i, j = pairs[:, 0], pairs[:, 1]
    d = world.pos[j] - world.pos[i]
    a = i[(d[:, 0] == 0.0) & (d[:, 1] == 0.0)] * GOLDEN_ANGLE
    unit = np.ascontiguousarray(np.column_stack((np.cos(a), np.sin(a))))
    separate_kernel(world.pos, pairs, moving, hold, gap, unit)


def contact_search(pos: np.ndarray, reach: float, episode: np.ndarray | None) -> np.ndarray:
    """The pairs (i < j, ascending) of positions `pos` at most `reach` apart, of one
    episode: the tick's first contact search, by the contact cells' kernel. The pairs of a k-d tree
    (_contact_search) in the same order, 6 to 18 times faster from 100 to 100k agents."""
    inv_cell = 1.0 / (reach * CELL_WIDENING)
    pos = np.ascontiguousarray(pos, dtype=np.float64)
    return all_touching_pairs(pos, inv_cell, reach * reach, _episodes(episode))


def resolve_collisions_numpy(world: World, before: np.ndarray) -> None:
    """resolve_collisions, step for step, in numpy: the reference of its kernels, and the
    path of worlds under KERNEL_MIN_AGENTS agents."""
    if world.n < 2:
        return
    reach = 2.0 * world.params.radius
    pairs = _contact_search(world.lifted(world.pos), reach)
    # One order for the pairs (the kd-tree's is its own): the pushes are summed in it.
    pairs = _sorted_pairs(pairs, world.n)
    cells = None
    for _ in range(world.params.collision_passes):
        if len(pairs) == 0:
            return
        separate_pairs(world, pairs)
        world._keep_in_bounds()
        cells = _ContactCells(world.pos, reach, world.episode)
        pairs = cells.pairs_touching(world.pos, _unique_agents(pairs, world.n))
    # From here on agents only go back to where they started the tick. The cells keep
    # the positions of the last pass: exact for every agent not yet put back. A pair of
    # two agents put back (both where they started) may be missed, or found: either way
    # it changes nothing, as neither has moved, so neither is put back for it (and a
    # round that finds only such pairs ends the loop as a round that finds none).
    if cells is None:
        cells = _ContactCells(world.pos, reach, world.episode)
    for _ in range(REVERT_ROUNDS):
        if len(pairs) == 0:
            return
        stuck = _unique_agents(_pressing(pairs, world.pos, before), world.n)
        moved = world.pos[stuck, 0] != before[stuck, 0]
        moved |= world.pos[stuck, 1] != before[stuck, 1]
        stuck = stuck[moved]
        if len(stuck) == 0:
            return  # the tick started with touching bodies (built by hand); leave them
        world.pos[stuck] = before[stuck]
        pairs = cells.pairs_touching(world.pos, stuck)


def separate_pairs(world: World, pairs: np.ndarray) -> None:
    i, j = pairs[:, 0], pairs[:, 1]
    d = world.pos[j] - world.pos[i]
    dist = np.hypot(d[:, 0], d[:, 1])
    coincident = dist == 0.0
    if np.any(coincident):
        a = i[coincident] * GOLDEN_ANGLE
        d[coincident] = np.column_stack((np.cos(a), np.sin(a)))
        dist[coincident] = 1.0
    gap = (2.0 + PUSH_MARGIN) * world.params.radius
    overlap = gap - np.where(coincident, 0.0, dist)
    # An agent standing still holds its ground (robots brake): a mover that runs into it
    # is moved back the whole way; two movers, or two standing agents, share the push.
    if world.params.hold_ground:
        share_i = push_share(world._moving[i], world._moving[j])
    else:
        share_i = np.full(len(i), 0.5)
    push = d * (overlap / dist)[:, None]
    n = world.n
    for axis in (0, 1):
        # bincount is the fast, deterministic scatter-add (same as np.add.at).
        world.pos[:, axis] += np.bincount(
            j, push[:, axis] * (1.0 - share_i), minlength=n
        ) - np.bincount(i, push[:, axis] * share_i, minlength=n)


def _contact_search(pos: np.ndarray, reach: float) -> np.ndarray:
    """The pairs of positions `pos` at most `reach` apart, in no order: one k-d tree (a
    copy of `pos`, World.lifted in a batch) asked for all its pairs. The reference's first
    contact search (contact_search's pairs, sorted); the later, smaller searches use
    _ContactCells."""
    tree = cKDTree(pos, balanced_tree=False, compact_nodes=False)
    return tree.query_pairs(reach, output_type="ndarray")


def _sorted_pairs(pairs: np.ndarray, n: int) -> np.ndarray:
    """Pairs (i < j) in ascending (i, j) order."""
    if len(pairs) < 2:
        return pairs
    key = np.sort(pairs[:, 0].astype(np.int64) * n + pairs[:, 1])
    return np.column_stack((key // n, key % n)).astype(np.intp)


class _ContactCells:
    """Agents bucketed by square cells just wider than the contact distance `reach`, as one
    sorted array of cell keys: the agents within `reach` of a point are among those of the
    3 x 3 cells around it, which are three runs of consecutive keys. A few hundred searches
    a tick cost a sort of the keys and two binary searches per run, against a k-d tree's
    per-search set-up; the pairs found are exactly the same."""

    def __init__(self, pos: np.ndarray, reach: float, episode: np.ndarray | None = None) -> None:
        self.reach = reach
        self.inv_cell = 1.0 / (reach * CELL_WIDENING)
        #: Batched episodes: each episode's cells are shifted along x by this many columns
        #: times its number, so cells of two episodes are never neighbours.
        self.episode = episode
        self.shift = 0
        if episode is not None:
            self.shift = int(np.floor(np.clip(pos[:, 0] * self.inv_cell, -1e9, 1e9)).max()) + 8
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

    def _cell(self, pos: np.ndarray, agents: np.ndarray | None = None) -> np.ndarray:
        # Clipped so that a position far outside any field cannot overflow the keys.
        cell = np.floor(np.clip(pos * self.inv_cell, -1e9, 1e9)).astype(np.int64)
        if self.episode is not None:
            ep = self.episode if agents is None else self.episode[agents]
            cell[:, 0] += ep * self.shift
        return cell

    def pairs_touching(self, pos: np.ndarray, agents: np.ndarray) -> np.ndarray:
        """Unique pairs (i < j), at least one of them in `agents`, at most `reach` apart at
        `pos`, among agents still where they were when the cells were made (see above)."""
        a, b = self._near(pos, agents)
        n = len(pos)
        d = take_rows(pos, b) - take_rows(pos, a)
        touching = (a != b) & (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] <= self.reach**2)
        if self.episode is not None:
            touching &= self.episode[a] == self.episode[b]
        lo, hi = np.minimum(a, b)[touching], np.maximum(a, b)[touching]
        key = np.unique(lo * n + hi)
        return np.column_stack((key // n, key % n))

    def _near(self, pos: np.ndarray, agents: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs (agent, agent of a neighbouring cell)."""
        cell = self._cell(take_rows(pos, agents), agents)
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
