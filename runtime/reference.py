"""The reference executor: the same execution semantics as runtime/engine.py written per
agent and per controller with plain loops and the scalar primitives. It is the test oracle:
on small worlds both must agree step for step."""

from __future__ import annotations

import math

import numpy as np

from hitabc.core.vocabulary import FLAG_FEATURE_KINDS
from hitabc.library.model import Feature
from hitabc.runtime.engine import controller_levels
from hitabc.runtime.program import ATOMIC, BEHAVIOR, JOINT, RuntimeProgram
from hitabc.runtime.reference_primitives import (
    action_ref,
    feature_ref,
    resolve_ref,
    step_motion_ref,
)
from hitabc.runtime.scenario import Scenario


class Node:
    """One agent or controller: its HFA stack as a list of [instance, state] levels, and the
    Done flag of every level (flags[k] belongs to level k)."""

    def __init__(self) -> None:
        self.stack: list[list[int]] = []
        self.flags: list[bool] = [False]
        self.entered = False

    def flag(self, level: int) -> bool:
        return self.flags[level] if level < len(self.flags) else False

    def set_flag(self, level: int, value: bool) -> None:
        while len(self.flags) <= level:
            self.flags.append(False)
        self.flags[level] = value


class ReferenceEngine:
    def __init__(self, program: RuntimeProgram, scenario: Scenario) -> None:
        self.program = program
        self.world = scenario.world
        self.scenario = scenario
        h = scenario.hierarchy
        self.agents = [Node() for _ in range(self.world.n)]
        self.ctls = [Node() for _ in range(h.n)]
        self.parent = list(h.ctl_parent)
        self.ctl_group = list(h.ctl_group)
        levels = controller_levels(scenario)
        self.ctl_order = sorted(range(h.n), key=lambda c: (int(levels[c]), c))
        entry = scenario.entry
        if entry.owner_kind == "agent":
            for i, node in enumerate(self.agents):
                if self.world.controller[i] < 0:
                    self.start_top(node, entry.id, ("agent", i))
        else:
            for c, node in enumerate(self.ctls):
                if self.parent[c] < 0:
                    self.start_top(node, entry.id, ("ctl", c))

    # -- stacks ---------------------------------------------------------------------------
    def start_top(self, node: Node, iid: int, who: tuple[str, int]) -> None:
        node.flags = [False]
        node.stack = [[iid, 0]]
        self.enter(node, 0, self.program.instances[iid].start, who)

    def enter(self, node: Node, level: int, s: int, who: tuple[str, int]) -> None:
        iid = node.stack[level][0]
        node.stack = node.stack[: level + 1]
        node.stack[level][1] = s
        node.flags = node.flags[: level + 1]
        node.entered = True
        st = self.program.instances[iid].states[s]
        if st.kind == BEHAVIOR:
            node.stack.append([st.child, 0])
            self.enter(node, level + 1, self.program.instances[st.child].start, who)
        elif st.kind == JOINT:
            self.direct(who[1], st.members)

    def direct(self, c: int, members: tuple[int | str | None, ...]) -> None:
        for g, member in enumerate(members):
            if member is None:
                continue
            subs = [
                ("agent", i, n)
                for i, n in enumerate(self.agents)
                if self.world.controller[i] == c and self.world.group[i] == g
            ]
            subs += [
                ("ctl", k, n)
                for k, n in enumerate(self.ctls)
                if self.parent[k] == c and self.ctl_group[k] == g
            ]
            for kind, k, node in subs:
                if member == "done":
                    node.stack = []
                    node.flags = [True]
                else:
                    self.start_top(node, int(member), (kind, k))

    # -- one tick -------------------------------------------------------------------------
    def step(self) -> None:
        for i, node in enumerate(self.agents):
            self.transit(node, ("agent", i))
        for c in self.ctl_order:
            self.transit(self.ctls[c], ("ctl", c))
        speeds, turns = [], []
        for i, node in enumerate(self.agents):
            sp, tu = self.act(i, node)
            speeds.append(sp)
            turns.append(tu)
        for node in self.agents:
            node.entered = False
        step_motion_ref(self.world, speeds, turns)

    def act(self, i: int, node: Node) -> tuple[float, float]:
        if not node.stack:
            return 0.0, 0.0
        iid, s = node.stack[-1]
        st = self.program.instances[iid].states[s]
        if st.kind != ATOMIC:
            return 0.0, 0.0
        targets = [resolve_ref(self.world, self.program.targets[t], i) for t in st.targets]
        return action_ref(st.primitive, self.world, i, node.entered, *targets, numbers=st.numbers)

    def transit(self, node: Node, who: tuple[str, int]) -> None:
        for level in reversed(range(len(node.stack))):
            if level >= len(node.stack):
                continue
            iid, s = node.stack[level]
            inst = self.program.instances[iid]
            fn = inst.transitions[s]
            if fn is None:
                continue
            row = np.array([[self.feature(f, node, level, who) for f in inst.features]])
            choice = int(fn.next_states(row)[0])
            if choice < 0:
                continue
            t = inst.label_index[s][choice]
            if t == s and t != inst.done_index:
                continue
            if t == inst.done_index:
                node.set_flag(level, True)
                t = inst.start
            self.enter(node, level, t, who)

    # -- features -------------------------------------------------------------------------
    def feature(self, f: Feature, node: Node, level: int, who: tuple[str, int]) -> float:
        if f.kind == "done":
            return float(node.flag(level + 1))
        if f.kind == "finished":
            return float(node.flag(level))
        if who[0] == "agent":
            return self.agent_feature(f, who[1])
        return self.group_feature(f, who[1])

    def agent_feature(self, f: Feature, i: int) -> float:
        if f.kind in FLAG_FEATURE_KINDS:
            return float(self.agents[i].flag(0))
        targets = [resolve_ref(self.world, self.program.targets[t], i) for t in f.targets or ()]
        return feature_ref(f.primitive or "", self.world, i, *targets, numbers=f.numbers or ())

    def group_feature(self, f: Feature, c: int) -> float:
        values: list[float] = []
        per_group = f.per_group or {}
        for g in f.groups or ():
            spec = per_group[str(g)]
            for i in range(self.world.n):
                if self.world.controller[i] == c and self.world.group[i] == g:
                    values.append(self.agent_feature(spec, i))
            for k in range(len(self.ctls)):
                if self.parent[k] == c and self.ctl_group[k] == g:
                    values.append(
                        float(self.ctls[k].flag(0))
                        if spec.kind in FLAG_FEATURE_KINDS
                        else self.group_feature(spec, k)
                    )
        if not values:
            return 0.0
        agg = f.aggregator
        if agg == "Max":
            return max(values)
        if agg == "Min":
            return min(values)
        if agg == "Sum":
            return sum(values)
        if agg == "Range":
            return max(values) - min(values)
        mean = sum(values) / len(values)
        if agg == "Variation":
            if mean == 0.0:
                return 0.0
            return math.sqrt(sum((v - mean) ** 2 for v in values) / len(values)) / abs(mean)
        return mean

    # -- inspection -----------------------------------------------------------------------
    def stacks(self) -> list[list[tuple[int, int]]]:
        return [[(a, b) for a, b in n.stack] for n in self.agents + self.ctls]
