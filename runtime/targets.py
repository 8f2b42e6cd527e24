"""Context targets (markers, self, the associated target, closest agents in a scope of the
hierarchy) resolved for many querying agents at once, with k-d trees shared per tick."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from hitabc.core.errors import LibraryError
from hitabc.core.vocabulary import SCOPES
from hitabc.library.model import Target
from hitabc.runtime.jit import KERNEL_MIN_AGENTS
from hitabc.runtime.ranking import rank_closest, rank_numpy
from hitabc.runtime.spatial import PointIndex, nearest_by_index, take_rows
from hitabc.runtime.world import World

#: Smallest separation of hierarchy keys along the k-d tree's third axis.
BIG_MIN = 1e6

#: A group or own-group scope is read off the parent scope's neighbour rows when its
#: candidates are at least this share of the parent's; sparser ones get their own tree.
DERIVE_MIN_SHARE = 0.5

#: In worlds of KERNEL_MIN_AGENTS or more, a scope's queriers are ranked by the compiled
#: brute force (runtime/ranking.py) when they have at most this many candidates in all: a
#: team's, or a batch of teams' (20 episodes of 102 agents: 208,000); more, and they are
#: read off the parent scope's neighbour rows or a tree of the scope's own.
KERNEL_BRUTE_FORCE_MAX = 400_000

#: Queriers left over by the parent rows are ranked by brute force when they have at most
#: this many candidates in all; more, and the scope builds its own tree.
BRUTE_FORCE_MAX = 20_000

PARENT = ("parent", -1)

#: On a toroidal field, closest agents are ranked by brute force, this many queriers a time.
TOROIDAL_CHUNK = 256

TargetKey = tuple[Any, ...]
ScopeKey = tuple[str, int]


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


def target_key(expr: Target) -> TargetKey:
    """The hashable normal form of a target expression; LibraryError if it is malformed."""
    kind = expr.kind
    if kind == "marker":
        if expr.name is None:
            raise LibraryError(f"malformed target expression {expr!r}: a marker needs its name")
        return ("marker", expr.name)
    if kind in ("self", "associated"):
        return (kind,)
    if kind == "closest":
        scope, rank = expr.scope, 1 if expr.rank is None else expr.rank
        group = (-1 if expr.group is None else expr.group) if scope == "group" else -1
        if scope not in SCOPES or rank < 1 or (scope == "group" and group < 0):
            raise LibraryError(
                f"malformed target expression {expr!r}: bad scope {scope!r}, rank {rank} "
                f"or group {group}"
            )
        return ("closest", scope, group, rank)
    raise LibraryError(f"unknown target kind {kind!r} in {expr!r}")


def _gather(world: World, idx: np.ndarray, index: np.ndarray) -> Resolved:
    """Agent targets by index (-1 = none); invalid ones fall back to the querying agent."""
    valid = index >= 0
    src = np.where(valid, index, idx)
    return Resolved(take_rows(world.pos, src), world.heading[src], valid, index)


#: _pick_ranks sorts each row when there are at most this many (speed only).
PICK_BY_SORT_MAX = 64


def _pick_ranks(rows: np.ndarray, usable: np.ndarray, ranks: int) -> np.ndarray:
    """The 1st..ranks-th usable entry of each row (rows nearest first); -1 where a row has
    fewer usable entries. Rows are short, so this walks columns, not rows (but for a few
    rows, where one stable sort per row costs fewer numpy calls)."""
    if len(rows) <= PICK_BY_SORT_MAX:
        # Usable entries first, each row's in column order; then the first `ranks` of them.
        first = np.argsort(~usable, axis=1, kind="stable")[:, :ranks]
        at = np.arange(len(rows))[:, None]
        out = np.where(usable[at, first], rows[at, first], -1)
        if out.shape[1] < ranks:
            out = np.hstack([out, np.full((len(rows), ranks - out.shape[1]), -1, np.int64)])
        return out
    out = np.full((len(rows), ranks), -1, dtype=np.int64)
    count = np.zeros(len(rows), dtype=np.int64)
    for c in range(rows.shape[1]):
        u = usable[:, c]
        count += u
        for r in range(min(ranks, c + 1)):
            np.copyto(out[:, r], rows[:, c], where=u & (count == r + 1))
    return out


def _any_per_row(mask: np.ndarray) -> np.ndarray:
    """np.any(mask, axis=1), column by column: a reduction along rows this short (a few
    columns) costs numpy about 130 us per 10k rows, the column ORs 15-20 us."""
    if mask.shape[1] == 0:
        return np.zeros(len(mask), dtype=bool)
    out = mask[:, 0].copy()
    for c in range(1, mask.shape[1]):
        out |= mask[:, c]
    return out


def _count_per_row(mask: np.ndarray) -> np.ndarray:
    """np.count_nonzero(mask, axis=1), column by column (see _any_per_row)."""
    if mask.shape[1] == 0:
        return np.zeros(len(mask), dtype=np.int64)
    out = mask[:, 0].astype(np.int64)
    for c in range(1, mask.shape[1]):
        out += mask[:, c]
    return out


def shortest_displacement(world: World, d: np.ndarray) -> np.ndarray:
    """Displacements (rows of dx, dy) on a toroidal field the short way round: each
    component brought into [-side / 2, side / 2] (the minimum image)."""
    size = np.array([world.params.width, world.params.height], dtype=np.float64)
    return d - size * np.round(d / size)


def nearest_image(world: World, at: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """The image of each position nearest the matching row of `at`, on a toroidal field."""
    return at + shortest_displacement(world, pos - at)


def grandparent_keys(world: World) -> np.ndarray:
    """Per agent, the parent of its controller (-1: none, or no hierarchy known)."""
    ctrl, up = world.controller, world.ctl_parent
    if up is None or len(up) == 0:
        return np.full(world.n, -1, dtype=np.int64)
    return np.where(ctrl >= 0, up[np.clip(ctrl, 0, len(up) - 1)], -1)


def _one_key_per_episode(episode: np.ndarray | None, key: np.ndarray) -> bool:
    """Whether the keys (all >= 0) and the episodes of a batch correspond one to one."""
    if episode is None or len(key) == 0:
        return False
    pairs = np.unique(episode * (int(key.max()) + 1) + key)
    return len(pairs) == len(np.unique(episode)) == len(np.unique(key))


class _Scope:
    """Who may be found in one scope this tick. Every agent has a hierarchy key (-1 =
    outside); a candidate is found only by queriers with the same key: the controller for
    scopes parent and group n, controller and group for scope mine."""

    def __init__(self, world: World, scope: str, group: int) -> None:
        ctrl, grp = world.controller, world.group
        member = (ctrl >= 0) & (grp >= 0)
        if scope == "grandparent":
            # Keyed by the controller above each agent's controller: the agents of every
            # sub-controller of one parent find each other.
            self.key = grandparent_keys(world)
            self.is_cand = self.key >= 0
        elif scope == "mine":
            n_groups = int(grp.max()) + 1 if len(grp) else 1
            self.key = np.where(member, ctrl * n_groups + grp, -1)
            self.is_cand = member
        else:
            self.key = np.where(ctrl >= 0, ctrl, -1)
            self.is_cand = ctrl >= 0 if scope == "parent" else member & (grp == group)
        self.cand = np.flatnonzero(self.is_cand)
        cand_key = self.key[self.cand]
        # At least one bin, so that a world with no hierarchy at all can still be indexed.
        per_key = np.bincount(cand_key, minlength=max(int(self.key.max(initial=-1)) + 1, 1))
        # Candidates a querier could find, itself excluded: 0 means the answer is "none".
        self.available = np.where(self.key >= 0, per_key[np.maximum(self.key, 0)], 0)
        self.available = self.available - self.is_cand
        self.max_per_key = int(per_key.max(initial=0))
        self.single_key = self.max_per_key > 0 and int(np.count_nonzero(per_key)) == 1
        self.only_key = int(cand_key[0]) if self.single_key else -1
        #: Whether the world's shared neighbour rows are this scope's: every agent is a
        #: candidate, and all have one key, or in a batch each episode's agents share a
        #: key no other episode has (the shared query ranks within each episode).
        self.whole_world = len(self.cand) == world.n and (
            self.single_key or _one_key_per_episode(world.episode, self.key)
        )

    @cached_property
    def sorted_key(self) -> np.ndarray:
        return self.key[self.sorted_cand]

    @cached_property
    def sorted_cand(self) -> np.ndarray:
        """Candidates ordered by key (and by index within a key)."""
        return self.cand[np.argsort(self.key[self.cand], kind="stable")]

    def lookup(self, q: np.ndarray) -> np.ndarray:
        """The one candidate sharing each querier's key, for scopes with at most one
        candidate per key (a Head group): a sorted-key search instead of a tree."""
        if len(self.sorted_key) == 0:
            return np.full(len(q), -1, dtype=np.int64)
        qk = self.key[q]
        at = np.minimum(np.searchsorted(self.sorted_key, qk), len(self.sorted_key) - 1)
        hit = (self.sorted_key[at] == qk) & (self.sorted_cand[at] != q)
        return np.where(hit, self.sorted_cand[at], -1)


class _Neighbours:
    """k-nearest rows (agent indices, nearest first, -1 = none) among one scope's
    candidates. One tree serves all controllers: candidates are lifted along a third axis
    by key * BIG, so no search crosses from one key into another."""

    def __init__(self, world: World, scope: _Scope) -> None:
        self.world, self.scope = world, scope
        self.big = max(BIG_MIN, 1e3 * float(np.hypot(world.params.width, world.params.height)))
        self.shares_world_tree = scope.whole_world
        self.tree: PointIndex | None = None

    def rows(self, q: np.ndarray, k: int) -> np.ndarray:
        """(len(q), k) rows for the queriers q; self appears in its own row when it is a
        candidate. A row with a -1 lists every candidate its querier can find."""
        scope = self.scope
        if self.shares_world_tree:
            return take_rows(self.world.neighbours(k)[0], q)
        out = np.full((len(q), k), -1, dtype=np.int64)
        # A one-key tree holds that key's candidates only: other keys find nothing.
        ask = scope.key[q] == scope.only_key if scope.single_key else scope.key[q] >= 0
        if not ask.any():
            return out
        if self.tree is None:
            self.tree = PointIndex(self._points(scope.cand))
        kq = min(k, len(scope.cand))
        bound = np.inf if scope.single_key else self.big / 2.0
        nb, _ = nearest_by_index(self.tree, self._points(q[ask]), kq, bound)
        out[ask, :kq] = np.where(nb >= 0, scope.cand[np.maximum(nb, 0)], -1)
        return out

    def _points(self, agents: np.ndarray) -> np.ndarray:
        pos = take_rows(self.world.pos, agents)
        if self.scope.single_key:
            return pos
        return np.column_stack((pos, self.scope.key[agents] * self.big))


class _ParentRows:
    """The parent scope's neighbour rows for every agent, computed once per tick; the
    parent target reads them directly and denser group and own-group targets filter them
    (their candidates share the querier's controller, so they appear in the same rows)."""

    def __init__(self, world: World, scope: _Scope, k: int) -> None:
        self.k = k
        self.rows = _Neighbours(world, scope).rows(np.arange(world.n), k)
        self.exhausted = _any_per_row(self.rows < 0)


class _ScopeAnswer:
    """One scope's closest agents for one tick, filled lazily for the agents that ask and
    then sliced: from the parent rows when those are at hand, else from a lookup (one
    candidate per key) or the scope's own tree."""

    def __init__(self, resolver: TargetResolver, skey: ScopeKey, ranks: int) -> None:
        self.resolver = resolver
        self.world = resolver.world
        self.skey = skey
        self.ranks = ranks
        self.scope = resolver.scope(skey)
        self.own: _Neighbours | None = None
        # One row per rank (not per agent): reading and writing whole ranks for many agents
        # is then 1-D indexing, several times faster than picking rows of a 2-D array.
        self.chosen = np.full((ranks, self.world.n), -1, dtype=np.int64)
        self.done = self.scope.available == 0
        self.n_open = int(np.count_nonzero(~self.done))
        #: Agents not answered yet; once none are left, answering is a plain lookup.
        self.n_left = self.n_open

    def answer(self, idx: np.ndarray, rank: int) -> np.ndarray:
        """Agent index of the rank-th closest candidate for each querying agent (-1 = none)."""
        if self.n_left:
            need = idx[~self.done[idx]]
            if len(need):
                # A few askers get answers of their own; many, and everyone is answered at once.
                self._fill(need if 4 * len(need) < self.n_open else np.flatnonzero(~self.done))
        return self.chosen[rank - 1][idx]

    def _fill(self, q: np.ndarray) -> None:
        self.done[q] = True
        self.n_left = int(np.count_nonzero(~self.done))
        if self.scope.max_per_key <= 1:
            self.chosen[0][q] = self.scope.lookup(q)
            return
        if self.world.params.toroidal:
            # The trees measure straight across the field; on a torus every querier's
            # candidates are ranked by their shortest distances round it.
            for lo in range(0, len(q), TOROIDAL_CHUNK):
                part = q[lo : lo + TOROIDAL_CHUNK]
                self._choose(part, self._by_brute_force(part))
            return
        # The compiled brute force is cheaper than a tree of the scope's own, and than the
        # parent rows while the candidates are few; the parent rows cost little when they
        # are the world's own (and the query is asked anyway).
        free = self.resolver.scope(PARENT).whole_world
        limit = BRUTE_FORCE_MAX if free else KERNEL_BRUTE_FORCE_MAX
        if (
            self.world.n >= KERNEL_MIN_AGENTS
            and int(self.scope.available[q].sum()) + len(q) <= limit
        ):
            self._choose(q, self._by_brute_force(q))
            return
        parent = self.resolver.parent_rows(self.skey, self.ranks)
        if parent is not None:
            q = self._from_parent(q, parent)
        if len(q):
            self._from_own_tree(q)

    def _from_parent(self, q: np.ndarray, parent: _ParentRows) -> np.ndarray:
        """Fill from the parent rows; return the queriers those rows cannot settle."""
        rows = take_rows(parent.rows, q)
        usable = (rows >= 0) & (rows != q[:, None])
        if self.skey != PARENT:
            safe = np.maximum(rows, 0)
            usable &= self.scope.is_cand[safe]
            if self.skey[0] == "mine":
                usable &= self.scope.key[safe] == self.scope.key[q][:, None]
        picked = _pick_ranks(rows, usable, self.ranks)
        settled = (picked[:, -1] >= 0) | parent.exhausted[q]
        settled |= _count_per_row(usable) >= self.scope.available[q]
        if settled.all():
            self._choose(q, picked)
            return q[:0]
        self._choose(q[settled], picked[settled])
        return q[~settled]

    def _from_own_tree(self, q: np.ndarray) -> None:
        sizes = self.scope.available[q] + 1
        if int(sizes.sum()) <= BRUTE_FORCE_MAX:
            self._choose(q, self._by_brute_force(q))
            return
        if self.own is None:
            self.own = _Neighbours(self.world, self.scope)
        rows = self.own.rows(q, self.ranks + 1)
        self._choose(q, _pick_ranks(rows, (rows >= 0) & (rows != q[:, None]), self.ranks))

    def _choose(self, q: np.ndarray, picked: np.ndarray) -> None:
        """Record picked (len(q), ranks) as the answers of the queriers q."""
        for r in range(self.ranks):
            self.chosen[r][q] = picked[:, r]

    def _by_brute_force(self, q: np.ndarray) -> np.ndarray:
        """Every querier against every candidate of its key, ranked by distance and then
        index (runtime/ranking.py); cheaper than a tree for small groups."""
        scope, params = self.scope, self.world.params
        size = (params.width, params.height) if params.toroidal else None
        rank = rank_closest if self.world.n >= KERNEL_MIN_AGENTS else rank_numpy
        return rank(
            q, scope.key, scope.sorted_key, scope.sorted_cand, self.world.pos, self.ranks, size
        )


class TargetResolver:
    """Resolves target expressions for any subset of agents; per-tick caches follow
    `world.tick`, and each scope's search is built once and shared by all its ranks."""

    def __init__(self, world: World, exprs: Iterable[Target] = ()) -> None:
        self.world = world
        self._ranks: dict[ScopeKey, int] = {}
        self._tick = world.tick
        self._answers: dict[ScopeKey, _ScopeAnswer] = {}
        self._scopes: dict[ScopeKey, _Scope] = {}
        self._parent: _ParentRows | None = None
        self._hierarchy = (world.controller.copy(), world.group.copy())
        for expr in exprs:
            self.declare(expr)

    def declare(self, expr: Target) -> TargetKey:
        """Announce a target that will be resolved, so one query fetches all its ranks."""
        key = target_key(expr)
        if key[0] == "closest":
            skey = (key[1], key[2])
            self._ranks[skey] = max(self._ranks.get(skey, 1), key[3])
        return key

    def new_tick(self) -> None:
        """Forget this tick's answers (automatic when `world.tick` has moved on). Who is in
        which scope is kept while the controller and group arrays stay the same."""
        self._answers.clear()
        self._parent = None
        self._tick = self.world.tick
        hierarchy = self._hierarchy
        if not (
            np.array_equal(hierarchy[0], self.world.controller)
            and np.array_equal(hierarchy[1], self.world.group)
        ):
            self._scopes.clear()
            self._hierarchy = (self.world.controller.copy(), self.world.group.copy())

    def resolve(self, expr: Target, idx: np.ndarray) -> Resolved:
        """The target `expr` as seen by each agent of `idx` (unique agent indices)."""
        return self.resolve_key(target_key(expr), np.asarray(idx, dtype=np.int64))

    def resolve_key(self, key: TargetKey, idx: np.ndarray) -> Resolved:
        found = self._resolve_key(key, idx)
        if not self.world.params.toroidal:
            return found
        # On a toroidal field each target is the image nearest the agent that asks, so that
        # every feature and steering primitive reads the shortest way round.
        pos = nearest_image(self.world, take_rows(self.world.pos, idx), found.pos)
        return Resolved(pos, found.heading, found.valid, found.index)

    def _resolve_key(self, key: TargetKey, idx: np.ndarray) -> Resolved:
        if self._tick != self.world.tick:
            self.new_tick()
        kind = key[0]
        if kind == "self":
            return _gather(self.world, idx, idx)
        if kind == "marker":
            return self._marker(key[1], idx)
        if kind == "associated":
            return self._associated(idx)
        return _gather(self.world, idx, self._closest((key[1], key[2]), key[3], idx))

    # -- shared per-tick structures -------------------------------------------------------

    def scope(self, skey: ScopeKey) -> _Scope:
        if skey not in self._scopes:
            self._scopes[skey] = _Scope(self.world, *skey)
        return self._scopes[skey]

    def parent_rows(self, skey: ScopeKey, ranks: int) -> _ParentRows | None:
        """The parent rows, when worth using for scope skey: always for the parent scope
        itself; for a dense enough derived scope, when the parent target is in use anyway
        or its rows come free from the world's shared neighbour query."""
        if skey[0] == "grandparent":  # its candidates lie outside the querier's controller
            return None
        parent_scope = self.scope(PARENT)
        if skey != PARENT:
            share = len(self.scope(skey).cand) / max(len(parent_scope.cand), 1)
            cheap = parent_scope.whole_world
            if share < DERIVE_MIN_SHARE or not (PARENT in self._ranks or cheap):
                return None
        k = self._parent_columns()
        if self._parent is None or self._parent.k < k:
            self._parent = _ParentRows(self.world, parent_scope, k)
        return self._parent

    def _parent_columns(self) -> int:
        """Columns for the parent rows: self, the parent ranks in use, and a spare one for
        derived scopes, whose candidates are only part of each row."""
        k = self._ranks.get(PARENT, 0) + 1
        for skey, ranks in self._ranks.items():
            if skey != PARENT:
                k = max(k, ranks + 2)
        return max(k, 2)

    # -- target kinds ---------------------------------------------------------------------

    def _marker(self, name: str, idx: np.ndarray) -> Resolved:
        world = self.world
        point = world.markers.get(name)
        none = np.full(len(idx), -1, dtype=np.int64)
        if world.agent_markers is not None and name in world.agent_markers:
            at = take_rows(world.agent_markers[name], idx)
            return Resolved(at, np.zeros(len(idx)), np.ones(len(idx), bool), none)
        if point is None:
            return Resolved(world.pos[idx], world.heading[idx], np.zeros(len(idx), bool), none)
        # A marker has no orientation of its own; it reads as facing +x.
        pos = np.tile(np.asarray(point, dtype=np.float64), (len(idx), 1))
        return Resolved(pos, np.zeros(len(idx)), np.ones(len(idx), bool), none)

    def _associated(self, idx: np.ndarray) -> Resolved:
        world = self.world
        valid = world.assoc_valid[idx]
        agent = np.where(valid, world.assoc_agent[idx], -1)
        is_point = valid & (agent < 0)
        src = np.where(agent >= 0, agent, idx)
        pos = np.where(is_point[:, None], world.assoc_point[idx], world.pos[src])
        heading = np.where(is_point, 0.0, world.heading[src])
        return Resolved(pos, heading, valid, agent)

    def _closest(self, skey: ScopeKey, rank: int, idx: np.ndarray) -> np.ndarray:
        ranks = max(self._ranks.get(skey, 1), rank)
        self._ranks[skey] = ranks
        answer = self._answers.get(skey)
        if answer is None or answer.ranks < ranks:
            answer = _ScopeAnswer(self, skey, ranks)
            self._answers[skey] = answer
        return answer.answer(idx, rank)
