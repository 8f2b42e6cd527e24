"""Judging a run by a scenario's tests (docs/language.md, Scenarios): a compiled test tree
evaluated on the engine's state after a tick, and the hold that turns "met" into "success"."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.library.nodes import Const, FeatureAt, Op
from hitabc.library.scenario_data import (
    ControllerFeature,
    Criterion,
    CriterionOp,
    Distance,
    FormationCriterion,
    InState,
    Over,
    Scenario,
)
from hitabc.runtime.engine import Engine, aggregate
from hitabc.runtime.formation import (
    FormationMetrics,
    Thresholds,
    formation_metrics,
    formation_ok,
    formation_ok_many,
)
from hitabc.runtime.targets import shortest_displacement
from hitabc.runtime.transitions import evaluate_condition

#: The hold of a success test that names none (docs/language.md).
DEFAULT_HOLD = 300


class Judge:
    """Evaluates a scenario's compiled tests against one engine, or against one episode of a
    batched engine (runtime/batch.py): its agent rows `agents` and controllers `ctls` (slices
    of the engine's), with its own markers. Members are kept relative to the episode's first
    row, so `rebase` follows the episode when a batch drops others."""

    def __init__(
        self,
        engine: Engine,
        scenario: Scenario | None,
        agents: slice | None = None,
        ctls: slice | None = None,
        markers: dict[str, tuple[float, float]] | None = None,
    ) -> None:
        self.engine = engine
        self.scenario = scenario
        self.success = scenario.success if scenario is not None else None
        self.failure = scenario.failure if scenario is not None else None
        a = agents or slice(0, engine.world.n)
        c = ctls or slice(0, len(engine.ctl_parent))
        self.markers = dict(engine.world.markers if markers is None else markers)
        self._local_agents, self._local_ctls = self._group_members(a, c)
        self._names = [[s.name for s in inst.states] for inst in engine.program.instances]
        self.last_formation: FormationMetrics | None = None
        self.thresholds = Thresholds()
        #: The formation answers this judge's batch shares (None: computed here).
        self.shared: SharedFormations | None = None
        self._local_top = np.flatnonzero(engine.ctl_parent[c] < 0)
        self._local_top_agents = np.flatnonzero(engine.world.controller[a] < 0)
        self.rebase(engine, a.start, c.start)
        for marker in scenario.test_markers() if scenario is not None else ():
            if marker not in self.markers:
                raise RunError(
                    f"the scenario's test names the marker '{marker}', which this run does "
                    "not place"
                )

    def rebase(self, engine: Engine, agent_start: int, ctl_start: int) -> None:
        """Follow the episode to `engine`, where its rows start at agent_start and its
        controllers at ctl_start."""
        self.engine = engine
        self._rows = slice(agent_start, agent_start + self._n)
        self._agents = {k: v + agent_start for k, v in self._local_agents.items()}
        self._ctls = {k: v + ctl_start for k, v in self._local_ctls.items()}
        self._top = self._local_top + ctl_start
        self._top_agents = self._local_top_agents + agent_start

    # -- the groups a test names -----------------------------------------------------------
    def _group_members(
        self, agents: slice, ctls: slice
    ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        e = self.engine
        h = e.scenario.hierarchy
        program = e.program
        agent_names: dict[str, list[int]] = {}
        ctl_names: dict[str, list[int]] = {}

        def group_name(ctl: int, index: int) -> str:
            groups = program.controllers[h.ctl_type[ctl]].groups
            return groups[index].name if 0 <= index < len(groups) else ""

        w = e.world
        self._n = agents.stop - agents.start
        for i in range(agents.start, agents.stop):
            c = int(w.controller[i])
            name = e.scenario.type_names[i] if c < 0 else group_name(c, int(w.group[i]))
            agent_names.setdefault(name, []).append(i - agents.start)
        for c in range(ctls.start, ctls.stop):
            p = h.ctl_parent[c]
            if p >= 0:
                ctl_names.setdefault(group_name(p, h.ctl_group[c]), []).append(c - ctls.start)
        return (
            {k: np.asarray(v, dtype=np.int64) for k, v in agent_names.items()},
            {k: np.asarray(v, dtype=np.int64) for k, v in ctl_names.items()},
        )

    def top_done(self) -> bool:
        """Whether every top-level node of the episode has finished (Engine.top_done)."""
        e = self.engine
        if e.scenario.entry.owner_kind == "agent":
            return bool(np.all(e.agents.done[self._top_agents, 0]))
        return bool(np.all(e.ctls.done[self._top, 0]))

    def _members(self, group: str) -> tuple[np.ndarray, np.ndarray]:
        empty = np.zeros(0, dtype=np.int64)
        return self._agents.get(group, empty), self._ctls.get(group, empty)

    # -- evaluation ------------------------------------------------------------------------
    def met(self) -> bool:
        """Whether the success test holds now (without one: the entry behavior is Done)."""
        if self.success is None:
            return self.top_done()
        return self.value(self.success) != 0.0

    def failed(self) -> bool:
        return self.failure is not None and self.value(self.failure) != 0.0

    def value(self, node: Criterion) -> float:
        if isinstance(node, Const):
            return float(node.value)
        if isinstance(node, CriterionOp):
            args = [np.array([self.value(a)]) for a in node.args]
            expr = Op(node.op, tuple(FeatureAt(i) for i in range(len(args))))
            return float(evaluate_condition(expr, np.column_stack(args))[0])
        if isinstance(node, ControllerFeature):
            if len(self._top) == 0:
                return 0.0
            return float(self.engine.controller_feature(node.feature, self._top[:1])[0])
        if isinstance(node, InState):
            return self._in_state(node)
        if isinstance(node, Over):
            return self._over(node)
        if isinstance(node, Distance):
            agents, _ = self._members(node.group)
            if len(agents) == 0:
                return 0.0
            world = self.engine.world
            away = world.pos[agents] - np.asarray(self.markers[node.marker])
            if world.params.toroidal:  # the short way round, as the agents sense it
                away = shortest_displacement(world, away)
            return float(np.hypot(*away.T).max())
        return self._formation(node)

    def _in_state(self, q: InState) -> float:
        agents, ctls = self._members(q.group)
        hits = np.concatenate(
            [
                self._nodes_in(self.engine.agents, agents, q.state),
                self._nodes_in(self.engine.ctls, ctls, q.state),
            ]
        )
        if q.quantifier == "count":
            return float(hits.sum())
        if q.quantifier == "any":
            return float(hits.any())
        return float(len(hits) > 0 and hits.all())

    def _nodes_in(self, stacks: Any, nodes: np.ndarray, state: str) -> np.ndarray:
        """Per node: whether `state` is its current state at some level of its stack (for
        Done: whether its top level's Done flag is set)."""
        if state == "Done":
            return stacks.done[nodes, 0].astype(bool)
        out = np.zeros(len(nodes), dtype=bool)
        for k, i in enumerate(nodes):
            for level in range(int(stacks.depth[i])):
                inst = int(stacks.inst[i, level])
                if inst >= 0 and self._names[inst][int(stacks.state[i, level])] == state:
                    out[k] = True
                    break
        return out

    def _over(self, o: Over) -> float:
        agents, ctls = self._members(o.group)
        e = self.engine
        values = []
        if len(agents):
            values.append(e.agent_feature(o.feature, agents))
        if len(ctls):
            values.append(e.controller_feature(o.feature, ctls))
        if not values:
            return 0.0
        v = np.concatenate(values)
        return float(aggregate(o.aggregator, v, np.zeros(len(v), dtype=np.int64), 1)[0])

    def _formation(self, f: FormationCriterion, keep: bool = False) -> float:
        """1.0 when formation(...) holds now (formation_ok); with keep, its metrics are
        computed in full and kept in last_formation. A judge of a batch's episode reads the
        answer its batch computed for all its episodes this tick (SharedFormations)."""
        if self.shared is not None and not keep:
            return self.shared.value(self, f)
        heads, _ = self._members(f.head)
        tails, _ = self._members(f.tail)
        if len(heads) != 1 or len(tails) != 1:
            return 0.0
        w, rows, a0 = self.engine.world, self._rows, self._rows.start
        args = (
            w.pos[rows],
            w.heading[rows],
            int(heads[0]) - a0,
            int(tails[0]) - a0,
            self.markers[f.goal],
            f.angle,
        )
        if not keep:
            return float(formation_ok(*args, self.thresholds))
        m = formation_metrics(*args)
        self.last_formation = m
        return float(m.ok(self.thresholds))

    def formation_now(self) -> FormationMetrics | None:
        """The formation metrics of the success test's first formation(...), now."""
        node = self.scenario.first_formation() if self.scenario is not None else None
        if node is None:
            return None
        self._formation(node, keep=True)
        return self.last_formation


class SharedFormations:
    """The formation(...) answers of every episode of a batch, computed once a tick for all
    of them (formation_ok_many) when the first judge asks, for the judges in `judges` (the
    batch's episodes not ended yet, in row order). Each answer is the one the judge would
    compute alone."""

    def __init__(self, judges: list[Judge]) -> None:
        self.judges = judges
        #: The world, tick and criterion the answers are of.
        self._asked: tuple[Any, int, FormationCriterion] | None = None
        self._values: dict[int, float] = {}

    def value(self, judge: Judge, f: FormationCriterion) -> float:
        world = judge.engine.world
        asked = self._asked
        if (
            asked is None
            or asked[0] is not world
            or asked[1] != world.tick
            or asked[2] != f
            or id(judge) not in self._values
        ):
            self._values = self._compute(f)
            self._asked = (world, world.tick, f)
        return self._values[id(judge)]

    def _compute(self, f: FormationCriterion) -> dict[int, float]:
        values = {id(j): 0.0 for j in self.judges}
        ask = []
        for j in self.judges:
            heads, _ = j._members(f.head)
            tails, _ = j._members(f.tail)
            if len(heads) == 1 and len(tails) == 1:
                ask.append((j, int(heads[0]), int(tails[0])))
        if not ask:
            return values
        world = ask[0][0].engine.world
        ok = formation_ok_many(
            world.pos,
            world.heading,
            np.array([j._rows.start for j, _, _ in ask], dtype=np.int64),
            np.array([j._rows.stop for j, _, _ in ask], dtype=np.int64),
            np.array([h for _, h, _ in ask], dtype=np.int64),
            np.array([t for _, _, t in ask], dtype=np.int64),
            np.array([j.markers[f.goal] for j, _, _ in ask], dtype=np.float64).reshape(-1, 2),
            f.angle,
            ask[0][0].thresholds,
        )
        for (j, _, _), v in zip(ask, ok.tolist(), strict=True):
            values[id(j)] = float(v)
        return values


@dataclass
class HoldTracker:
    """Counts consecutive ticks a test is met: success once it has been met for `hold`
    ticks running (a hold of 0 or 1: the first tick it is met)."""

    hold: int
    first_met: int | None = None
    streak_start: int | None = None
    streak: int = 0
    longest: int = 0
    breaks: int = 0
    last_break: int | None = None
    history: list[tuple[int, int]] = field(default_factory=list)

    def update(self, tick: int, met: bool) -> bool:
        if met:
            if self.streak == 0:
                self.streak_start = tick
                if self.first_met is None:
                    self.first_met = tick
            self.streak += 1
            self.longest = max(self.longest, self.streak)
        elif self.streak:
            self.breaks += 1
            self.last_break = tick
            self.streak = 0
        return self.streak >= max(1, self.hold)

    def reason(self, limit: int) -> str:
        """Why a run without success failed (its step limit reached)."""
        if self.first_met is None:
            return f"never met in {limit} ticks"
        if self.streak:
            return (
                f"met at tick {self.first_met}; held {self.streak} of {self.hold} ticks "
                "when the step limit came"
            )
        return (
            f"met at tick {self.first_met} but broke at tick {self.last_break} "
            f"(held at most {self.longest} of {self.hold} ticks)"
        )


def finite(x: float) -> float | None:
    return x if math.isfinite(x) else None
