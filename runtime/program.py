"""The runtime's view of a (compiled or trained) library: instances with their states,
features and transition functions resolved to indices, ready for execution."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from hitabc.core.errors import LibraryError, RunError
from hitabc.core.names import unknown_behavior
from hitabc.library.model import Controller, Feature, LibraryData, Target
from hitabc.library.model import Instance as LibraryInstance
from hitabc.runtime.transitions import TransitionFunction, transition_function

IDLE, ATOMIC, BEHAVIOR, JOINT = "start", "atomic", "behavior", "joint"


@dataclass
class State:
    name: str
    kind: str  # start | atomic | behavior | joint | done
    primitive: str = ""
    targets: tuple[str, ...] = ()
    child: int = -1
    members: tuple[int | str | None, ...] = ()
    numbers: tuple[float, ...] = ()  # an atomic's numeric arguments, after its targets


@dataclass
class Instance:
    """One specialised behavior: a base HFA with its parameters bound to targets."""

    id: int
    name: str
    behavior: str | None
    owner: str
    owner_kind: str
    states: list[State]
    features: tuple[Feature, ...]
    start: int
    done_index: int
    transitions: list[TransitionFunction | None] = field(default_factory=list)
    #: transitions[s] labels mapped to this instance's state indices
    label_index: list[list[int]] = field(default_factory=list)


def hierarchy_depth(instances: list[Instance]) -> int:
    """Levels of the deepest instance (1 for an atomic-only HFA), computed once per instance
    without recursion; an instance that contains itself is a LibraryError."""
    depth: dict[int, int] = {}
    for root in instances:
        stack, on_path = [(root.id, False)], set()
        while stack:
            iid, expanded = stack.pop()
            if iid in depth:
                continue
            children = [s.child for s in instances[iid].states if s.kind == BEHAVIOR]
            if expanded:
                on_path.discard(iid)
                depth[iid] = 1 + max((depth[c] for c in children), default=0)
                continue
            if iid in on_path:
                raise LibraryError(f"instance {instances[iid].name} contains itself")
            on_path.add(iid)
            stack.append((iid, True))
            stack.extend((c, False) for c in children if c not in depth)
    return max(depth.values(), default=1)


class RuntimeProgram:
    """Instances, targets and controllers of a library, checked for what execution needs."""

    def __init__(self, library: LibraryData) -> None:
        self.library = library
        #: Declared targets by name (the target resolver reads them).
        self.targets: Mapping[str, Target] = library.targets
        self.controllers: Mapping[str, Controller] = library.controllers
        self.agent_types: list[str] = sorted(library.agent_types)
        self.instances = [self._instance(d) for d in library.instances]
        self.depth = hierarchy_depth(self.instances)
        self.targets_used = [t for t in library.targets_used if t in self.targets]

    def _instance(self, d: LibraryInstance) -> Instance:
        states = [
            State(
                s.name,
                s.kind,
                s.primitive or "",
                s.targets or (),
                -1 if s.instance is None else s.instance,
                s.members or (),
                s.numbers or (),
            )
            for s in d.states
        ]
        names = [s.name for s in states]
        base = self.library.behaviors.get(d.behavior) if d.behavior else None
        start_label = base.start if base else "Start"
        inst = Instance(
            d.id,
            d.name,
            d.behavior,
            d.owner,
            d.owner_kind,
            states,
            d.features,
            names.index(start_label) if start_label in names else 0,
            names.index("Done") if "Done" in names else -1,
        )
        for s, state in enumerate(states):
            slot = base.transitions.get(state.name) if base else None
            where = f"behavior {d.behavior}, state {state.name}"
            fn = transition_function(slot, where) if slot else None
            if slot is None and base is None and s == 0 and len(states) > 1:
                fn = TransitionFunction([states[1].name], _always_first, "implicit", ())
            inst.transitions.append(fn)
            labels = fn.labels if fn else []
            unknown = [x for x in labels if x not in names]
            if unknown:
                raise LibraryError(f"{where}: transition to unknown state {unknown[0]!r}")
            inst.label_index.append([names.index(x) for x in labels])
        return inst

    def entry(self, name: str) -> Instance:
        entries = self.library.entries
        if name not in entries:
            raise RunError(unknown_behavior(name, entries, "entry"))
        return self.instances[entries[name]]


def _always_first(X: Any) -> Any:
    import numpy as np

    return np.zeros(len(X), dtype=np.int64)
