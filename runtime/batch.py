"""Batched episodes: many independent runs stepped by one engine over one world. Each
episode keeps its own field, markers, seed, agent counts and controllers; its agents are
lifted apart from every other episode's in all spatial searches (World.episode), so no
episode sees, touches or pushes another, and each one runs tick for tick as it would alone.
A tick's fixed cost (the Python and numpy calls of the engine, about the same for 5 agents
as for 500) is then paid once for the whole batch instead of once per run."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import Hierarchy, Scenario
from hitabc.runtime.world import World

#: World arrays with one row per agent, concatenated episode after episode.
_PER_AGENT = ("pos", "heading", "assoc_point", "assoc_valid", "memory")


def check_compatible(scenarios: Sequence[Scenario]) -> None:
    """Episodes of one batch share the entry, the physics (but for the field size) and the
    obstacles: a RunError names the first that differs."""
    first = scenarios[0]
    base = {**first.world.params.__dict__, "width": 0.0, "height": 0.0}
    for k, sc in enumerate(scenarios[1:], start=1):
        if sc.entry.id != first.entry.id:
            raise RunError(f"episode {k} runs '{sc.entry.name}', the batch '{first.entry.name}'")
        if {**sc.world.params.__dict__, "width": 0.0, "height": 0.0} != base:
            raise RunError(f"episode {k} has other world parameters than episode 0")
        if not np.array_equal(sc.world.obstacles, first.world.obstacles) or not np.array_equal(
            sc.world.boxes, first.world.boxes
        ):
            raise RunError(f"episode {k} has other obstacles than episode 0")
        if first.world.params.toroidal and (
            (sc.world.params.width, sc.world.params.height)
            != (first.world.params.width, first.world.params.height)
        ):
            raise RunError(f"episode {k} has another toroidal field than episode 0")
        if set(sc.world.markers) != set(first.world.markers):
            raise RunError(f"episode {k} has other markers than episode 0")


def merge_scenarios(scenarios: Sequence[Scenario]) -> Scenario:
    """One scenario of all the episodes' agents and controllers, episode after episode (so
    indices keep their order within an episode: ties between equal distances break the same
    way), with World.episode, field_hi and agent_markers set."""
    if not scenarios:
        raise RunError("a batch needs at least one episode")
    check_compatible(scenarios)
    worlds = [sc.world for sc in scenarios]
    sizes = [w.n for w in worlds]
    params = worlds[0].params
    width = max(w.params.width for w in worlds)
    height = max(w.params.height for w in worlds)
    hierarchy = Hierarchy()
    controller, group = [], []
    for sc in scenarios:
        offset = hierarchy.n
        h = sc.hierarchy
        for t, p, g in zip(h.ctl_type, h.ctl_parent, h.ctl_group, strict=True):
            hierarchy.add(t, p + offset if p >= 0 else -1, g)
        ctl = sc.world.controller
        controller.append(np.where(ctl >= 0, ctl + offset, -1))
        group.append(sc.world.group)
    type_names = [t for sc in scenarios for t in sc.type_names]
    types = sorted(set(type_names))
    world = World.from_arrays(
        np.concatenate([w.pos for w in worlds]),
        heading=np.concatenate([w.heading for w in worlds]),
        agent_type=np.array([types.index(t) for t in type_names], dtype=np.int64),
        controller=np.concatenate(controller),
        group=np.concatenate(group),
        params=type(params)(**{**params.__dict__, "width": width, "height": height}),
        obstacles=worlds[0].obstacles,
    )
    world.boxes = worlds[0].boxes
    for name in _PER_AGENT[2:]:
        getattr(world, name)[:] = np.concatenate([getattr(w, name) for w in worlds])
    world.episode = np.repeat(np.arange(len(worlds)), sizes)
    r = params.radius
    sides = np.array([(w.params.width - r, w.params.height - r) for w in worlds])
    world.field_hi = np.repeat(sides, sizes, axis=0)
    world.agent_markers = {
        name: np.repeat(np.array([w.markers[name] for w in worlds], dtype=np.float64), sizes, 0)
        for name in worlds[0].markers
    }
    world.markers = dict(worlds[0].markers)
    return Scenario(world, hierarchy, scenarios[0].entry, type_names)


def pack_batches(kinds: Sequence[Any], sizes: Sequence[int], batch_agents: int) -> list[list[int]]:
    """Indices in batches: those of one kind together, in their order, cut into the number
    of batches of about batch_agents agents that their total is nearest to (at least one),
    of about equal agents each. A kind of 2,040 agents is one batch rather than 2,000 and
    40: a batch's tick costs a fixed part and a part per agent, and an episode left over in
    a batch of its own would pay the whole fixed part alone."""
    by_kind: dict[Any, list[int]] = {}
    for i, kind in enumerate(kinds):
        by_kind.setdefault(kind, []).append(i)
    batches: list[list[int]] = []
    for members in by_kind.values():
        total = sum(sizes[i] for i in members)
        share = total / max(1, round(total / max(1, batch_agents)))
        current: list[int] = []
        filled = 0.0  # agents of this kind's earlier batches and of `current`
        cut = share  # where the current batch ends
        for i in members:
            if current and filled + sizes[i] / 2 > cut:
                batches.append(current)
                current, cut = [], filled + share
            current.append(i)
            filled += sizes[i]
        if current:
            batches.append(current)
    return batches


@dataclass
class BatchEngine:
    """An Engine over merged episodes, with each episode's agent rows and Done state."""

    engine: Engine
    #: episode e's agents are rows starts[e]:starts[e + 1] of the world
    starts: np.ndarray
    #: the top-level nodes (agents or controllers) of every episode, episode after episode,
    #: and where each episode's run of them starts
    top: np.ndarray
    top_starts: np.ndarray
    #: episode e's controllers are ctl_starts[e]:ctl_starts[e + 1] of the hierarchy
    ctl_starts: np.ndarray

    @classmethod
    def build(cls, program: RuntimeProgram, scenarios: Sequence[Scenario]) -> BatchEngine:
        merged = scenarios[0] if len(scenarios) == 1 else merge_scenarios(scenarios)
        engine = Engine(program, merged)
        sizes = [sc.world.n for sc in scenarios]
        starts = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        if merged.entry.owner_kind == "agent":
            top = np.flatnonzero(merged.world.controller < 0)
            owner = merged.world.episode[top] if merged.world.episode is not None else top * 0
        else:
            top = np.flatnonzero(engine.ctl_parent < 0)
            ctl_sizes = [sc.hierarchy.n for sc in scenarios]
            owner = np.repeat(np.arange(len(scenarios)), ctl_sizes)[top]
        counts = np.bincount(owner, minlength=len(scenarios))
        if np.any(counts == 0):
            raise RunError("every episode of a batch needs a top-level agent or controller")
        top_starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
        ctl_starts = np.concatenate(([0], np.cumsum([sc.hierarchy.n for sc in scenarios])))
        return cls(engine, starts, top, top_starts, ctl_starts.astype(np.int64))

    @property
    def world(self) -> World:
        return self.engine.world

    def __len__(self) -> int:
        return len(self.starts) - 1

    def rows(self, e: int) -> slice:
        return slice(int(self.starts[e]), int(self.starts[e + 1]))

    def ctl_rows(self, e: int) -> slice:
        return slice(int(self.ctl_starts[e]), int(self.ctl_starts[e + 1]))

    def step(self) -> None:
        self.engine.step()

    def done(self) -> np.ndarray:
        """Per episode: has every top-level node's behavior finished (Engine.top_done)?"""
        stacks = self.engine.agents if self.top_is_agents else self.engine.ctls
        return np.logical_and.reduceat(stacks.done[self.top, 0], self.top_starts)

    @property
    def top_is_agents(self) -> bool:
        return self.engine.scenario.entry.owner_kind == "agent"

    def ctl_episode(self) -> np.ndarray:
        """Per controller, its episode (episodes' controllers are merged episode after
        episode)."""
        return np.repeat(np.arange(len(self)), np.diff(self.ctl_starts))

    def compact(self, keep: np.ndarray) -> BatchEngine:
        """A batch of only the episodes where `keep` (bool per episode) is True, in the same
        order and state, mid-run: the others' agents and controllers are dropped, so the
        next ticks cost what the remaining episodes need."""
        old, w = self.engine, self.world
        agents = np.flatnonzero(np.repeat(keep, np.diff(self.starts)))
        ctls = np.flatnonzero(keep[self.ctl_episode()])
        world = _sliced_world(w, agents)
        new_ctl = np.full(len(old.ctl_parent) + 1, -1, dtype=np.int64)
        new_ctl[ctls] = np.arange(len(ctls))
        world.controller = new_ctl[w.controller[agents]]
        h = old.scenario.hierarchy
        hierarchy = Hierarchy(
            [h.ctl_type[c] for c in ctls],
            [int(new_ctl[h.ctl_parent[c]]) for c in ctls],
            [h.ctl_group[c] for c in ctls],
        )
        names = [old.scenario.type_names[i] for i in agents]
        scenario = Scenario(world, hierarchy, old.scenario.entry, names)
        engine = Engine(old.program, scenario, start=False)
        _copy_stacks(old.agents, engine.agents, agents)
        _copy_stacks(old.ctls, engine.ctls, ctls)
        engine.tick = old.tick
        engine.resolver._ranks = dict(old.resolver._ranks)
        sizes = np.diff(self.starts)[keep]
        starts = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        top_owner = np.repeat(
            np.arange(len(keep)), np.diff(np.append(self.top_starts, len(self.top)))
        )
        top_keep = keep[top_owner]
        if self.top_is_agents:
            remap = np.full(w.n, -1, dtype=np.int64)
            remap[agents] = np.arange(len(agents))
        else:
            remap = new_ctl[:-1]
        top = remap[self.top[top_keep]]
        counts = np.bincount(top_owner[top_keep], minlength=len(keep))[keep]
        top_starts = np.concatenate(([0], np.cumsum(counts)[:-1])).astype(np.int64)
        ctl_sizes = np.diff(self.ctl_starts)[keep]
        ctl_starts = np.concatenate(([0], np.cumsum(ctl_sizes))).astype(np.int64)
        return BatchEngine(engine, starts, top, top_starts, ctl_starts)


def _sliced_world(w: World, agents: np.ndarray) -> World:
    """The rows `agents` of world w, with every array and the tick they were at."""
    new_index = np.full(w.n, -1, dtype=np.int64)
    new_index[agents] = np.arange(len(agents))
    world = World.from_arrays(
        w.pos[agents],
        heading=w.heading[agents],
        agent_type=w.agent_type[agents],
        group=w.group[agents],
        params=w.params,
        markers=w.markers,
        obstacles=w.obstacles,
    )
    world.boxes = w.boxes
    assoc = w.assoc_agent[agents]
    world.assoc_agent = np.where(assoc >= 0, new_index[np.maximum(assoc, 0)], -1)
    world.assoc_point = w.assoc_point[agents]
    world.assoc_valid = w.assoc_valid[agents]
    world.memory = w.memory[agents]
    world.prev_pos = None if w.prev_pos is None else w.prev_pos[agents]
    if w.episode is not None:
        world.episode = np.unique(w.episode[agents], return_inverse=True)[1].astype(np.int64)
    world.field_hi = None if w.field_hi is None else w.field_hi[agents]
    if w.agent_markers is not None:
        world.agent_markers = {k: v[agents] for k, v in w.agent_markers.items()}
    world.tick = w.tick
    world._knn_k = w._knn_k
    return world


def _copy_stacks(src: Any, dst: Any, rows: np.ndarray) -> None:
    for name in ("inst", "state", "done", "depth", "entered"):
        setattr(dst, name, getattr(src, name)[rows].copy())
