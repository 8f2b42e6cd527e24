"""The vectorised executor: every agent's and controller's HFA stack as arrays, and one tick
that acts, transits and moves whole groups of agents at once (docs/execution.md)."""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from typing import Any

import numpy as np

from hitabc.core.errors import LibraryError
from hitabc.core.vocabulary import FLAG_FEATURE_KINDS
from hitabc.library.model import Feature
from hitabc.runtime.primitives import ACTIONS, BUILTIN_NAMES, FEATURES
from hitabc.runtime.program import ATOMIC, BEHAVIOR, JOINT, Instance, RuntimeProgram
from hitabc.runtime.scenario import Scenario
from hitabc.runtime.targets import Resolved, TargetResolver
from hitabc.runtime.world import World


class Stacks:
    """HFA stacks of n nodes: instance and state per level, the Done flag of every level, the
    number of levels in use, and whether the leaf state was entered since it last acted."""

    def __init__(self, n: int, depth: int) -> None:
        self.inst = np.full((n, depth + 1), -1, dtype=np.int64)
        self.state = np.zeros((n, depth + 1), dtype=np.int64)
        self.done = np.zeros((n, depth + 2), dtype=bool)
        self.depth = np.zeros(n, dtype=np.int64)
        self.entered = np.zeros(n, dtype=bool)

    @property
    def levels(self) -> int:
        return self.inst.shape[1]


def group_by(keys: np.ndarray, idx: np.ndarray) -> Iterator[tuple[int, np.ndarray]]:
    """(key, the idx rows with that key) for each distinct key, keys ascending."""
    if len(idx) == 0:
        return
    first = int(keys[0])
    if len(keys) < 2 or not (keys != first).any():
        yield first, idx  # one key (all agents in one state): nothing to sort
        return
    order = np.argsort(keys, kind="stable")
    sk = keys[order]
    cuts = (np.flatnonzero(sk[1:] != sk[:-1]) + 1).tolist()
    for lo, hi in zip([0, *cuts], [*cuts, len(order)], strict=True):
        chunk = order[lo:hi]
        yield int(sk[lo]), idx[chunk]


def _covers(computed: frozenset[int] | None, wanted: frozenset[int] | None) -> bool:
    """Whether features computed for the columns `computed` (None: all) serve a caller who
    wants `wanted` (None: all)."""
    return computed is None or (wanted is not None and wanted <= computed)


def controller_levels(scenario: Scenario) -> np.ndarray:
    """0 for controllers of basic agents, 1 + the highest sub-controller's level otherwise."""
    h = scenario.hierarchy
    level = np.zeros(h.n, dtype=np.int64)
    for c in reversed(range(h.n)):  # sub-controllers are created after their parents
        p = h.ctl_parent[c]
        if p >= 0:
            level[p] = max(level[p], level[c] + 1)
    return level


class Engine:
    """Runs a RuntimeProgram in a Scenario, one synchronous tick at a time."""

    def __init__(self, program: RuntimeProgram, scenario: Scenario, start: bool = True) -> None:
        """start=False leaves every stack empty, for a caller that fills them itself (a
        batch dropping its finished episodes, runtime/batch.py)."""
        self.program = program
        self.scenario = scenario
        self.world: World = scenario.world
        h = scenario.hierarchy
        self.ctl_parent = np.asarray(h.ctl_parent, dtype=np.int64)
        self.ctl_group = np.asarray(h.ctl_group, dtype=np.int64)
        self.agents = Stacks(self.world.n, program.depth)
        self.ctls = Stacks(h.n, program.depth)
        self.resolver = TargetResolver(
            self.world, [program.targets[t] for t in program.targets_used]
        )
        self._target_exprs = program.targets
        self.tick = 0
        n_groups = 1 + max(
            [int(self.world.group.max(initial=-1))] + [int(self.ctl_group.max(initial=-1))]
        )
        has_ctl = self.world.controller >= 0
        self.agent_members = [
            np.flatnonzero(has_ctl & (self.world.group == g)) for g in range(n_groups)
        ]
        self.ctl_members = [
            np.flatnonzero((self.ctl_parent >= 0) & (self.ctl_group == g)) for g in range(n_groups)
        ]
        levels = controller_levels(scenario)
        self.ctl_by_level = [
            np.flatnonzero(levels == lv) for lv in range(int(levels.max(initial=-1)) + 1)
        ]
        #: Features already evaluated this transit, per state: (the group's nodes, rows).
        self._ready: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._ready_for: tuple[Any, ...] | None = None
        self._state_stride = 1 + max((len(i.states) for i in program.instances), default=1)
        #: Per (instance, states...): the feature columns their transition functions read.
        self._reads: dict[tuple[int, ...], frozenset[int] | None] = {}
        if start:
            self._start(scenario.entry)

    # -- set-up ---------------------------------------------------------------------------
    def _start(self, entry: Instance) -> None:
        if entry.owner_kind == "agent":
            top = np.flatnonzero(self.world.controller < 0)
            self._start_top(self.agents, top, entry.id)
        else:
            top = np.flatnonzero(self.ctl_parent < 0)
            self._start_top(self.ctls, top, entry.id)

    def _start_top(self, stacks: Stacks, nodes: np.ndarray, iid: int) -> None:
        if len(nodes) == 0:
            return
        stacks.done[nodes] = False
        stacks.inst[nodes] = -1
        stacks.inst[nodes, 0] = iid
        self._enter(stacks, nodes, 0, iid, self.program.instances[iid].start)

    def _enter(self, stacks: Stacks, nodes: np.ndarray, level: int, iid: int, s: int) -> None:
        """Nodes (all running instance iid at `level`) enter state s: lower levels are
        dropped, a sub-behavior starts at its start state, a joint directs the groups."""
        inst = self.program.instances[iid]
        stacks.state[nodes, level] = s
        stacks.depth[nodes] = level + 1
        stacks.done[nodes, level + 1 :] = False
        stacks.inst[nodes, level + 1 :] = -1
        stacks.entered[nodes] = True
        st = inst.states[s]
        if st.kind == BEHAVIOR:
            if level + 1 >= stacks.levels:
                raise LibraryError(f"behavior hierarchy deeper than {stacks.levels} levels")
            stacks.inst[nodes, level + 1] = st.child
            self._enter(stacks, nodes, level + 1, st.child, self.program.instances[st.child].start)
        elif st.kind == JOINT:
            self._direct(nodes, st.members)

    def _direct(self, ctl_nodes: np.ndarray, members: tuple[int | str | None, ...]) -> None:
        """Every agent (or sub-controller) of each group switches to that group's member."""
        directing = np.zeros(len(self.ctl_parent), dtype=bool)
        directing[ctl_nodes] = True
        for g, member in enumerate(members):
            if member is None or g >= len(self.agent_members):
                continue
            agents = self.agent_members[g]
            agents = agents[directing[self.world.controller[agents]]]
            subs = self.ctl_members[g]
            subs = subs[directing[self.ctl_parent[subs]]]
            for stacks, nodes in ((self.agents, agents), (self.ctls, subs)):
                if member == "done":
                    stacks.depth[nodes] = 0
                    stacks.inst[nodes] = -1
                    stacks.done[nodes] = False
                    stacks.done[nodes, 0] = True
                else:
                    self._start_top(stacks, nodes, int(member))

    # -- one tick -------------------------------------------------------------------------
    def step(self) -> None:
        # Sense, decide, act: the states chosen from this tick's world give its motion.
        self._transit(self.agents, np.arange(self.world.n), is_agent=True)
        for ctls in self.ctl_by_level:
            self._transit(self.ctls, ctls, is_agent=False)
        speed, turn = self._commands(self._leaf_keys())
        self.agents.entered[:] = False
        self.world.step_motion(speed, turn)
        self.tick += 1

    def run(self, steps: int) -> None:
        for _ in range(steps):
            self.step()

    def _commands(self, keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(speed, turn): the motion command of every agent from its leaf state, `keys` as
        _leaf_keys gives them (0 for agents without an atomic leaf)."""
        n = self.world.n
        speed, turn = np.zeros(n), np.zeros(n)
        a = self.agents
        active = np.flatnonzero(keys >= 0)
        for key, idx in group_by(keys[active], active):
            inst = self.program.instances[key // self._state_stride]
            st = inst.states[key % self._state_stride]
            if st.kind != ATOMIC:
                continue
            targets = [self.resolve(t, idx) for t in st.targets]
            sp, tu = ACTIONS[st.primitive](self.world, idx, a.entered[idx], *targets, *st.numbers)
            speed[idx], turn[idx] = sp, tu
        return speed, turn

    def _leaf_keys(self) -> np.ndarray:
        """Each agent's leaf (instance, state) as one key; -1 with no behavior."""
        a = self.agents
        keys = np.full(self.world.n, -1, dtype=np.int64)
        active = np.flatnonzero(a.depth > 0)
        leaf = a.depth[active] - 1
        keys[active] = a.inst[active, leaf] * self._state_stride + a.state[active, leaf]
        return keys

    def resolve(self, target: str, idx: np.ndarray) -> Resolved:
        return self.resolver.resolve(self._target_exprs[target], idx)

    def _transit(self, stacks: Stacks, nodes: np.ndarray, is_agent: bool) -> None:
        """Transition functions, deepest level first, so a child's Done is seen by its
        parent in the same tick."""
        for level in reversed(range(stacks.levels)):
            idx = nodes[stacks.depth[nodes] > level]
            if len(idx) == 0:
                continue
            stride = self._state_stride
            keys = stacks.inst[idx, level] * stride + stacks.state[idx, level]
            # One sort for all groups; the consecutive groups of one instance go together.
            for iid, run in itertools.groupby(group_by(keys, idx), self._instance_of_group):
                self._transit_instance(
                    stacks, [(key % stride, sub) for key, sub in run], level, iid, is_agent
                )

    def _instance_of_group(self, group: tuple[int, np.ndarray]) -> int:
        return group[0] // self._state_stride

    def _transit_instance(
        self,
        stacks: Stacks,
        groups: list[tuple[int, np.ndarray]],
        level: int,
        iid: int,
        is_agent: bool,
    ) -> None:
        """Transit the nodes running instance iid at `level`, given as (state, nodes) groups
        in ascending state order, one group at a time. Every state of an instance reads the
        same features, which are elementwise per node and read nothing an earlier group's
        transition changes (only those nodes' own stacks), so they are evaluated once for
        all the groups with a transition function rather than once per group: every target
        and feature call has a fixed cost, and an instance is often spread over several
        states."""
        inst = self.program.instances[iid]
        with_fn = [(s, sub) for s, sub in groups if inst.transitions[s] is not None]
        if len(with_fn) > 1:
            columns = self._columns(inst, [s for s, _ in with_fn])
            X = self.features(
                stacks, inst, level, np.concatenate([g for _, g in with_fn]), is_agent, columns
            )
            start = 0
            for s, sub in with_fn:
                self._ready[s] = (sub, X[start : start + len(sub)])
                start += len(sub)
            self._ready_for = (stacks, level, iid, is_agent, columns)
        try:
            for s, sub in groups:
                self._transit_group(stacks, sub, level, iid, s, is_agent)
        finally:
            self._ready.clear()
            self._ready_for = None

    def _transit_group(
        self, stacks: Stacks, idx: np.ndarray, level: int, iid: int, s: int, is_agent: bool
    ) -> None:
        inst = self.program.instances[iid]
        fn = inst.transitions[s]
        if fn is None:
            return
        X = self.features(stacks, inst, level, idx, is_agent, self._columns(inst, [s]))
        choice = fn.next_states(X)
        mapping = np.asarray(inst.label_index[s] + [-1], dtype=np.int64)
        self.apply_next(stacks, idx, level, iid, s, mapping[np.where(choice >= 0, choice, -1)])

    def apply_next(
        self, stacks: Stacks, idx: np.ndarray, level: int, iid: int, s: int, nxt: np.ndarray
    ) -> None:
        """Nodes idx in state s move to nxt (a state index per node; negative or s: stay).
        Done sets the level's flag and re-enters the start state at once."""
        inst = self.program.instances[iid]
        for t, sub in group_by(nxt, idx):
            if t < 0 or (t == s and t != inst.done_index):
                continue
            if t == inst.done_index:
                stacks.done[sub, level] = True
                t = inst.start
            self._enter(stacks, sub, level, iid, t)

    def _columns(self, inst: Instance, states: list[int]) -> frozenset[int] | None:
        """The feature columns the transition functions of these states of inst read (None:
        any of them)."""
        key = (inst.id, *states)
        if key not in self._reads:
            reads: set[int] = set()
            for s in states:
                fn = inst.transitions[s]
                if fn is None:
                    continue
                if fn.reads is None:
                    self._reads[key] = None
                    break
                reads.update(fn.reads)
            else:
                self._reads[key] = frozenset(reads)
        return self._reads[key]

    # -- features -------------------------------------------------------------------------
    def features(
        self,
        stacks: Stacks,
        inst: Instance,
        level: int,
        idx: np.ndarray,
        is_agent: bool,
        columns: frozenset[int] | None = None,
    ) -> np.ndarray:
        """The (len(idx), features) matrix of inst's features for the nodes idx. With
        `columns`, only those are sure to be computed: a built-in feature no transition
        function reads is left 0 (built-ins compute without side effects; a user's feature
        is always computed, in case it keeps state of its own)."""
        ready = self._ready.get(int(stacks.state[idx[0], level])) if self._ready else None
        if (
            ready is not None
            and ready[0] is idx
            and self._ready_for is not None
            and self._ready_for[:4] == (stacks, level, inst.id, is_agent)
            and _covers(self._ready_for[4], columns)
        ):
            return ready[1]  # evaluated with the instance's other groups (_transit_instance)
        X = np.zeros((len(idx), len(inst.features)))
        # Features of one instance often name the same targets (MoveBetweenAvoid resolves
        # 4 distinct ones for 8 uses): resolved once here for all of them, as nothing
        # changes the world while features are read.
        shared: dict[str, Resolved] = {}
        for j, f in enumerate(inst.features):
            if columns is not None and j not in columns and self._builtin_feature(f):
                continue
            if f.kind == "done":
                X[:, j] = stacks.done[idx, level + 1]
            elif f.kind == "finished":
                X[:, j] = stacks.done[idx, level]
            elif is_agent:
                X[:, j] = self.agent_feature(f, idx, shared)
            else:
                X[:, j] = self.group_feature(f, idx)
        return X

    @staticmethod
    def _builtin_feature(f: Feature) -> bool:
        """A flag, or a feature whose primitives (its own, or its groups' members' for a
        group feature) are all built in."""
        if f.kind in FLAG_FEATURE_KINDS:
            return True
        if f.per_group:
            return all(Engine._builtin_feature(spec) for spec in f.per_group.values())
        return (f.primitive or "") in BUILTIN_NAMES

    def agent_feature(
        self, f: Feature, idx: np.ndarray, shared: dict[str, Resolved] | None = None
    ) -> np.ndarray:
        """Feature f of the agents idx. `shared` holds targets already resolved for the
        same agents; it is used and filled only for the built-in features, which read
        their targets and never write them (a user's feature gets targets of its own)."""
        if f.kind in FLAG_FEATURE_KINDS:  # a member's: its top level's flag
            return self.agents.done[idx, 0].astype(np.float64)
        primitive, names = f.primitive or "", f.targets or ()
        if shared is None or primitive not in BUILTIN_NAMES:
            targets = [self.resolve(t, idx) for t in names]
        else:
            targets = []
            for t in names:
                if t not in shared:
                    shared[t] = self.resolve(t, idx)
                targets.append(shared[t])
        return FEATURES[primitive](self.world, idx, *targets, *(f.numbers or ()))

    def controller_feature(self, f: Feature, idx: np.ndarray) -> np.ndarray:
        if f.kind in FLAG_FEATURE_KINDS:
            return self.ctls.done[idx, 0].astype(np.float64)
        return self.group_feature(f, idx)

    def group_feature(self, f: Feature, ctl_idx: np.ndarray) -> np.ndarray:
        """Aggregate a feature over each controller's members of the feature's groups; an
        empty group aggregates to 0."""
        agg = f.aggregator or ""
        n = len(self.ctl_parent)
        wanted = np.zeros(n, dtype=bool)
        wanted[ctl_idx] = True
        values: list[np.ndarray] = []
        owners: list[np.ndarray] = []
        per_group = f.per_group or {}
        for g in f.groups or ():
            spec = per_group[str(g)]
            if g < len(self.agent_members):
                ag = self.agent_members[g]
                ag = ag[wanted[self.world.controller[ag]]]
                if len(ag):
                    values.append(self.agent_feature(spec, ag))
                    owners.append(self.world.controller[ag])
                cm = self.ctl_members[g]
                cm = cm[wanted[self.ctl_parent[cm]]]
                if len(cm):
                    values.append(self.controller_feature(spec, cm))
                    owners.append(self.ctl_parent[cm])
        if not values:
            return np.zeros(len(ctl_idx))
        return aggregate(agg, np.concatenate(values), np.concatenate(owners), n)[ctl_idx]

    # -- inspection -----------------------------------------------------------------------
    def leaf_names(self) -> tuple[list[str], list[str]]:
        """Per agent: the instance name and state name at the bottom of its stack."""
        a = self.agents
        behaviors, states = [], []
        for i in range(self.world.n):
            d = int(a.depth[i])
            if d == 0:
                behaviors.append("Done" if a.done[i, 0] else "-")
                states.append("-")
                continue
            inst = self.program.instances[int(a.inst[i, d - 1])]
            behaviors.append(inst.name)
            states.append(inst.states[int(a.state[i, d - 1])].name)
        return behaviors, states

    def top_done(self) -> bool:
        """True when every top-level node's behavior has finished."""
        if self.scenario.entry.owner_kind == "agent":
            top = self.world.controller < 0
            return bool(np.all(self.agents.done[top, 0]))
        top = self.ctl_parent < 0
        return bool(np.all(self.ctls.done[top, 0]))


def aggregate(agg: str, values: np.ndarray, owners: np.ndarray, n: int) -> np.ndarray:
    """Max, Min, Average, Range, Sum or Variation of values per owner (0..n-1); 0 for an
    owner with none. Variation is the coefficient of variation, the population standard
    deviation over the mean (0 when the mean is 0)."""
    count = np.bincount(owners, minlength=n)
    if agg in ("Average", "Sum", "Variation"):
        total = np.bincount(owners, weights=values, minlength=n)
        if agg == "Sum":
            return total
        mean = np.divide(total, count, out=np.zeros(n), where=count > 0)
        if agg == "Average":
            return mean
        dev = values - mean[owners]
        var = np.divide(
            np.bincount(owners, weights=dev * dev, minlength=n),
            count,
            out=np.zeros(n),
            where=count > 0,
        )
        return np.divide(np.sqrt(var), np.abs(mean), out=np.zeros(n), where=mean != 0.0)
    hi = np.full(n, -np.inf)
    lo = np.full(n, np.inf)
    if agg in ("Max", "Range"):
        np.maximum.at(hi, owners, values)
    if agg in ("Min", "Range"):
        np.minimum.at(lo, owners, values)
    out = {"Max": hi, "Min": lo}.get(agg)
    if out is None:
        out = hi - lo
    return np.where(count > 0, out, 0.0)
