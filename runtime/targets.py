"""Context targets (markers, self, the associated target, closest agents in a scope of the
hierarchy) resolved for many querying agents at once, with k-d trees shared per tick."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from hitabc.errors import LibraryError

from .world import World, sort_ties

#: Smallest separation of hierarchy keys along the k-d tree's third axis.
BIG_MIN = 1e6

#: Queries smaller than this run on one thread: spawning workers costs more than it saves.
PARALLEL_QUERY_MIN = 2000

SCOPES = ("group", "mine", "parent")

TargetKey = tuple[Any, ...]


@dataclass
class Resolved:
    """Targets of k querying agents, aligned with their indices. An invalid target (empty
    group, missing marker, no association) has valid False, and pos and heading equal to the
    querying agent's own, so geometry on it never produces NaN."""

    pos: np.ndarray
    heading: np.ndarray
    valid: np.ndarray
    index: np.ndarray

    def __len__(self) -> int:
        return len(self.valid)


def target_key(expr: Mapping[str, Any]) -> TargetKey:
    """The hashable normal form of a target expression; LibraryError if it is malformed."""
    try:
        kind = expr["kind"]
        if kind == "marker":
            return ("marker", str(expr["name"]))
        if kind in ("self", "associated"):
            return (kind,)
        if kind == "closest":
            scope, rank = expr["scope"], int(expr.get("rank", 1))
            if scope not in SCOPES or rank < 1:
                raise ValueError(f"bad scope {scope!r} or rank {rank}")
            group = int(expr["group"]) if scope == "group" else -1
            if scope == "group" and group < 0:
                raise ValueError(f"bad group {group}")
            return ("closest", scope, group, rank)
    except (KeyError, TypeError, ValueError) as e:
        raise LibraryError(f"malformed target expression {dict(expr)!r}: {e}") from e
    raise LibraryError(f"unknown target kind {kind!r} in {dict(expr)!r}")


def _gather(world: World, idx: np.ndarray, index: np.ndarray) -> Resolved:
    """Agent targets by index (-1 = none); invalid ones fall back to the querying agent."""
    valid = index >= 0
    src = np.where(valid, index, idx)
    return Resolved(world.pos[src], world.heading[src], valid, index)


def _pick_ranks(agent: np.ndarray, query: np.ndarray, ranks: int) -> np.ndarray:
    """From neighbour rows (nearest first, -1 = none), the 1st..ranks-th that is not the
    querying agent itself; (m, ranks), -1 where a row runs out."""
    usable = (agent >= 0) & (agent != query[:, None])
    count = np.cumsum(usable, axis=1)
    out = np.full((len(query), ranks), -1, dtype=np.int64)
    for r in range(1, ranks + 1):
        hit = usable & (count == r)
        found = hit.any(axis=1)
        col = hit.argmax(axis=1)
        out[:, r - 1] = np.where(found, agent[np.arange(len(query)), col], -1)
    return out


class _ScopeAnswer:
    """One scope's closest agents for one tick: candidates, the search structure chosen for
    them, and the answers computed so far (filled lazily, then sliced)."""

    def __init__(self, world: World, scope: str, group: int, ranks: int) -> None:
        self.world = world
        self.ranks = ranks
        self.query_key, cand_mask = self._keys(world, scope, group)
        self.cand = np.flatnonzero(cand_mask)
        self.cand_key = self.query_key[self.cand]
        self.chosen = np.full((world.n, ranks), -1, dtype=np.int64)
        self.done = self.query_key < 0
        self.n_queriers = int(np.count_nonzero(~self.done))
        self.tree: cKDTree | None = None
        self.big = max(BIG_MIN, 1e3 * float(np.hypot(world.params.width, world.params.height)))
        self.single_key = len(self.cand) > 0 and bool(self.cand_key.min() == self.cand_key.max())
        self.mode = self._choose_mode()

    @staticmethod
    def _keys(world: World, scope: str, group: int) -> tuple[np.ndarray, np.ndarray]:
        """Per agent: the hierarchy key a candidate must share with the querier, and whether
        the agent is a candidate at all. Key -1 = not in the hierarchy."""
        ctrl, grp = world.controller, world.group
        member = (ctrl >= 0) & (grp >= 0)
        if scope == "parent":
            return np.where(ctrl >= 0, ctrl, -1), ctrl >= 0
        if scope == "mine":
            n_groups = int(grp.max()) + 1 if len(grp) else 1
            return np.where(member, ctrl * n_groups + grp, -1), member
        return np.where(ctrl >= 0, ctrl, -1), member & (grp == group)

    def _choose_mode(self) -> str:
        if len(self.cand) == 0 or self.n_queriers == 0:
            self.done[:] = True
            return "none"
        if np.bincount(self.cand_key).max() <= 1:
            order = np.argsort(self.cand_key, kind="stable")
            self.sorted_keys, self.sorted_cand = self.cand_key[order], self.cand[order]
            return "direct"
        if self.single_key and len(self.cand) == self.world.n:
            return "shared"
        return "tree"

    def answer(self, idx: np.ndarray, rank: int) -> np.ndarray:
        """Agent index of the rank-th closest candidate for each querying agent (-1 = none)."""
        need = idx[~self.done[idx]]
        if len(need):
            if 4 * len(need) < self.n_queriers:
                self._fill(need)
            else:
                self._fill(np.flatnonzero(~self.done))
        return self.chosen[idx, rank - 1]

    def _fill(self, q: np.ndarray) -> None:
        if self.mode == "direct":
            self.chosen[q, 0] = self._lookup(q)
        elif self.mode == "shared":
            agent, _ = self.world.neighbours(self.ranks + 1)
            q = np.arange(self.world.n)
            self.chosen[:] = _pick_ranks(agent, q, self.ranks)
        else:
            # A one-key tree holds only that key's candidates: other keys have none.
            q_in = q[self.query_key[q] == self.cand_key[0]] if self.single_key else q
            self.chosen[q_in] = _pick_ranks(self._query_tree(q_in), q_in, self.ranks)
        self.done[q] = True

    def _lookup(self, q: np.ndarray) -> np.ndarray:
        """At most one candidate per key: a sorted-key search instead of a tree."""
        keys, agents = self.sorted_keys, self.sorted_cand
        qk = self.query_key[q]
        at = np.minimum(np.searchsorted(keys, qk), len(keys) - 1)
        hit = (keys[at] == qk) & (agents[at] != q)
        return np.where(hit, agents[at], -1)

    def _query_tree(self, q: np.ndarray) -> np.ndarray:
        """Neighbour rows as agent indices, -1 where a row has no candidate of the same key."""
        k = min(self.ranks + 1, len(self.cand))
        if len(q) == 0:
            return np.zeros((0, k), dtype=np.int64)
        if self.tree is None:
            self.tree = cKDTree(self._points(self.cand), balanced_tree=False, compact_nodes=False)
        bound = np.inf if self.single_key else self.big / 2.0
        workers = -1 if len(q) >= PARALLEL_QUERY_MIN else 1
        dist, nb = self.tree.query(self._points(q), k=k, distance_upper_bound=bound,
                                   workers=workers)
        dist, nb = dist.reshape(len(q), k), nb.reshape(len(q), k)
        found = nb < len(self.cand)
        agent = np.where(found, self.cand[np.minimum(nb, len(self.cand) - 1)], -1)
        agent, _ = sort_ties(agent, dist)
        return agent

    def _points(self, agents: np.ndarray) -> np.ndarray:
        """2D positions, plus the hierarchy key scaled far apart when several keys share one
        tree, so no search ever crosses from one controller (or group) into another."""
        pos = self.world.pos[agents]
        if self.single_key:
            return pos
        return np.column_stack((pos, self.query_key[agents] * self.big))


class TargetResolver:
    """Resolves target expressions for any subset of agents; per-tick caches follow
    `world.tick`, and each scope's search is built once and shared by all its ranks."""

    def __init__(self, world: World, exprs: Iterable[Mapping[str, Any]] = ()) -> None:
        self.world = world
        self._ranks: dict[tuple[str, int], int] = {}
        self._answers: dict[tuple[str, int], _ScopeAnswer] = {}
        self._tick = world.tick
        for expr in exprs:
            self.declare(expr)

    def declare(self, expr: Mapping[str, Any]) -> TargetKey:
        """Announce a target that will be resolved, so one query fetches all its ranks."""
        key = target_key(expr)
        if key[0] == "closest":
            scope = (key[1], key[2])
            self._ranks[scope] = max(self._ranks.get(scope, 1), key[3])
        return key

    def new_tick(self) -> None:
        """Forget this tick's answers (automatic when `world.tick` has moved on)."""
        self._answers.clear()
        self._tick = self.world.tick

    def resolve(self, expr: Mapping[str, Any], idx: np.ndarray) -> Resolved:
        """The target `expr` as seen by each agent of `idx` (unique agent indices)."""
        return self.resolve_key(target_key(expr), np.asarray(idx, dtype=np.int64))

    def resolve_key(self, key: TargetKey, idx: np.ndarray) -> Resolved:
        if self._tick != self.world.tick:
            self.new_tick()
        world = self.world
        kind = key[0]
        if kind == "self":
            return _gather(world, idx, idx)
        if kind == "marker":
            return self._marker(key[1], idx)
        if kind == "associated":
            return self._associated(idx)
        return _gather(world, idx, self._closest(key[1], key[2], key[3], idx))

    def _marker(self, name: str, idx: np.ndarray) -> Resolved:
        world = self.world
        point = world.markers.get(name)
        if point is None:
            return Resolved(world.pos[idx], world.heading[idx], np.zeros(len(idx), bool),
                            np.full(len(idx), -1, dtype=np.int64))
        # A marker has no orientation of its own; it reads as facing +x.
        return Resolved(np.tile(np.asarray(point, dtype=np.float64), (len(idx), 1)),
                        np.zeros(len(idx)), np.ones(len(idx), bool),
                        np.full(len(idx), -1, dtype=np.int64))

    def _associated(self, idx: np.ndarray) -> Resolved:
        world = self.world
        valid = world.assoc_valid[idx]
        agent = np.where(valid, world.assoc_agent[idx], -1)
        is_agent = agent >= 0
        src = np.where(is_agent, agent, idx)
        pos = np.where((valid & ~is_agent)[:, None], world.assoc_point[idx], world.pos[src])
        heading = np.where(valid & ~is_agent, 0.0, world.heading[src])
        return Resolved(pos, heading, valid, agent)

    def _closest(self, scope: str, group: int, rank: int, idx: np.ndarray) -> np.ndarray:
        skey = (scope, group)
        ranks = max(self._ranks.get(skey, 1), rank)
        self._ranks[skey] = ranks
        answer = self._answers.get(skey)
        if answer is None or answer.ranks < ranks:
            answer = _ScopeAnswer(self.world, scope, group, ranks)
            self._answers[skey] = answer
        return answer.answer(idx, rank)
