"""The library as typed, immutable objects: what every phase after the compiler reads.

A `LibraryData` is built once from JSON that loading has already checked (the schema, then the
meaning: hitabc.library.files), and written back to the same JSON by `to_json`. Every object
is a frozen dataclass with slots; sequences are tuples and mappings read-only
(`types.MappingProxyType`), so a library cannot change under a reader: training makes a new
one (`dataclasses.replace`). The field names are those of docs/library-format.md."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, cast

from hitabc.library.base import (
    OPTIONAL,
    Frozen,
    _dataclass_json,
    _Json,
    _map,
    _names,
    freeze,
    thaw,
)
from hitabc.library.slots import Input, Rule, Slot

if TYPE_CHECKING:
    from hitabc.library.scenario_data import Scenario

__all__ = [
    "OPTIONAL",
    "AgentType",
    "Alias",
    "Behavior",
    "BehaviorLearner",
    "Controller",
    "Feature",
    "Frozen",
    "Group",
    "GroupFeature",
    "Input",
    "Instance",
    "InstanceState",
    "Joint",
    "Requirement",
    "LibraryData",
    "Rule",
    "Slot",
    "Target",
    "Training",
    "freeze",
    "thaw",
]


def _optional_names(values: Any) -> tuple[str, ...] | None:
    return None if values is None else _names(values)


@dataclass(frozen=True, slots=True)
class AgentType(_Json):
    atomic: tuple[str, ...]
    features: tuple[str, ...]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> AgentType:
        return cls(_names(doc["atomic"]), _names(doc["features"]))


@dataclass(frozen=True, slots=True)
class Group(_Json):
    """One group of a controller: its index, name and the type of its members."""

    index: int
    name: str
    type: str
    type_kind: str  # agent | controller

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Group:
        return cls(doc["index"], doc["name"], doc["type"], doc["type_kind"])


@dataclass(frozen=True, slots=True)
class Controller(_Json):
    groups: tuple[Group, ...]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Controller:
        return cls(tuple(Group.from_json(g) for g in doc["groups"]))


@dataclass(frozen=True, slots=True)
class Target(_Json):
    """A declared target: a marker by name, self, the associated agent, or the closest
    (rank 1) or second closest (rank 2) agent of a scope (and group)."""

    kind: str  # marker | self | associated | closest
    name: str | None = field(default=None, metadata=OPTIONAL)
    scope: str | None = field(default=None, metadata=OPTIONAL)
    rank: int | None = field(default=None, metadata=OPTIONAL)
    group: int | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Target:
        return cls(
            doc["kind"], doc.get("name"), doc.get("scope"), doc.get("rank"), doc.get("group")
        )


@dataclass(frozen=True, slots=True)
class BehaviorLearner(_Json):
    """A behavior's own learner setting: its trees pruned as C4.5 does, at confidence `prune`."""

    learner: str  # tree
    prune: float

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> BehaviorLearner:
        return cls(doc["learner"], doc["prune"])


@dataclass(frozen=True, slots=True)
class Behavior(_Json):
    """A behavior (an HFA) of the spec: its states, features and one slot per state."""

    owner: str
    owner_kind: str
    params: tuple[str, ...]
    start: str
    states: tuple[str, ...]
    state_calls: Mapping[str, str]
    features: tuple[str, ...]
    feature_types: tuple[str, ...]
    transitions: Mapping[str, Slot]
    #: state -> the features its transition reads (a `reads` line); absent: all of them
    reads: Mapping[str, tuple[str, ...]] | None = field(default=None, metadata=OPTIONAL)
    #: the behavior's own learner setting (a `learner tree(prune: CF)` line); absent: none
    learner: BehaviorLearner | None = field(default=None, metadata=OPTIONAL)
    #: every controller sharing it (`for A, B`), `owner` first
    owners: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Behavior:
        reads = doc.get("reads")
        learner = doc.get("learner")
        return cls(
            owner=doc["owner"],
            owner_kind=doc["owner_kind"],
            params=_names(doc["params"]),
            start=doc["start"],
            states=_names(doc["states"]),
            state_calls=MappingProxyType(dict(doc["state_calls"])),
            features=_names(doc["features"]),
            feature_types=_names(doc["feature_types"]),
            transitions=_map(doc["transitions"], Slot.from_json),
            reads=None if reads is None else _map(reads, _names),
            learner=None if learner is None else BehaviorLearner.from_json(learner),
            owners=_optional_names(doc.get("owners")),
        )

    def reads_of(self, state: str) -> tuple[str, ...] | None:
        """The features the transition of `state` reads, when a `reads` line names them."""
        return None if self.reads is None else self.reads.get(state)


@dataclass(frozen=True, slots=True)
class Alias(_Json):
    base: str
    params: tuple[str, ...]
    bindings: Mapping[str, str]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Alias:
        return cls(doc["base"], _names(doc["params"]), MappingProxyType(dict(doc["bindings"])))


@dataclass(frozen=True, slots=True)
class Requirement(_Json):
    """A `requires Group.P = Target` clause of a joint behavior."""

    group: str
    param: str
    target: str


@dataclass(frozen=True, slots=True)
class Joint(_Json):
    """A joint behavior: what each group of the controller does (None: it continues)."""

    controller: str
    params: tuple[str, ...]
    members: tuple[str | None, ...]
    requires: tuple[Requirement, ...]
    #: every controller sharing it (`on A, B`), `controller` first
    controllers: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)
    #: the group of each member when they are named (`Group: Behavior`)
    member_groups: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Joint:
        return cls(
            doc["controller"],
            _names(doc["params"]),
            tuple(doc["members"]),
            tuple(Requirement(r["group"], r["param"], r["target"]) for r in doc["requires"]),
            _optional_names(doc.get("controllers")),
            _optional_names(doc.get("member_groups")),
        )


@dataclass(frozen=True, slots=True)
class GroupFeature(_Json):
    controller: str
    params: tuple[str, ...]
    scope: str
    aggregator: str
    feature: str
    #: every controller sharing it (`on A, B`), `controller` first
    controllers: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> GroupFeature:
        return cls(
            doc["controller"],
            _names(doc["params"]),
            doc["scope"],
            doc["aggregator"],
            doc["feature"],
            _optional_names(doc.get("controllers")),
        )


@dataclass(frozen=True, slots=True)
class InstanceState(_Json):
    """A state of an instance: start, done, an atomic primitive on targets, a child
    instance (`behavior`), or a joint with one member per group."""

    name: str
    kind: str  # start | done | atomic | behavior | joint
    primitive: str | None = field(default=None, metadata=OPTIONAL)
    targets: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)
    instance: int | None = field(default=None, metadata=OPTIONAL)
    joint: str | None = field(default=None, metadata=OPTIONAL)
    bindings: Mapping[str, str] | None = field(default=None, metadata=OPTIONAL)
    #: a joint's members: an instance id, "done", or None (the group continues)
    members: tuple[int | str | None, ...] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> InstanceState:
        targets, members, bindings = doc.get("targets"), doc.get("members"), doc.get("bindings")
        return cls(
            doc["name"],
            doc["kind"],
            doc.get("primitive"),
            None if targets is None else _names(targets),
            doc.get("instance"),
            doc.get("joint"),
            None if bindings is None else MappingProxyType(dict(bindings)),
            None if members is None else tuple(members),
        )


@dataclass(frozen=True, slots=True)
class Feature(_Json):
    """A feature of an instance, bound: done, a primitive on targets, or a group feature
    (an aggregator over one bound feature per group)."""

    kind: str  # done | finished | primitive | group
    label: str | None = field(default=None, metadata=OPTIONAL)
    primitive: str | None = field(default=None, metadata=OPTIONAL)
    targets: tuple[str, ...] | None = field(default=None, metadata=OPTIONAL)
    group_feature: str | None = field(default=None, metadata=OPTIONAL)
    aggregator: str | None = field(default=None, metadata=OPTIONAL)
    groups: tuple[int, ...] | None = field(default=None, metadata=OPTIONAL)
    per_group: Mapping[str, Feature] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Feature:
        targets, groups, per_group = doc.get("targets"), doc.get("groups"), doc.get("per_group")
        return cls(
            doc["kind"],
            doc.get("label"),
            doc.get("primitive"),
            None if targets is None else _names(targets),
            doc.get("group_feature"),
            doc.get("aggregator"),
            None if groups is None else tuple(groups),
            None if per_group is None else _map(per_group, Feature.from_json),
        )


@dataclass(frozen=True, slots=True)
class Instance(_Json):
    """One specialised behavior: a behavior with its parameters bound to targets (or, with
    `behavior` None, a bare atomic member of a joint)."""

    id: int
    name: str
    behavior: str | None
    owner: str
    owner_kind: str
    bindings: Mapping[str, str]
    states: tuple[InstanceState, ...]
    features: tuple[Feature, ...]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Instance:
        return cls(
            doc["id"],
            doc["name"],
            doc.get("behavior"),
            doc["owner"],
            doc["owner_kind"],
            MappingProxyType(dict(doc["bindings"])),
            tuple(InstanceState.from_json(s) for s in doc["states"]),
            tuple(Feature.from_json(f) for f in doc["features"]),
        )


@dataclass(frozen=True, slots=True)
class Training:
    """What `hitabc train` recorded: the learner, its options, the seed, the sample count of
    every (behavior, state) and the demonstration files. Kept as written (read-only)."""

    record: Mapping[str, Frozen]

    @property
    def samples(self) -> Mapping[str, Mapping[str, int]]:
        return cast(Mapping[str, Mapping[str, int]], self.record.get("samples", {}))

    @property
    def learner(self) -> str:
        return str(self.record.get("learner", ""))

    @property
    def options(self) -> Mapping[str, Frozen]:
        """The learner's options as recorded (none: an empty mapping)."""
        return cast(Mapping[str, Frozen], self.record.get("options") or {})

    @property
    def seed(self) -> int | None:
        seed = self.record.get("seed")
        return None if seed is None else int(seed)

    @property
    def sources(self) -> tuple[str, ...]:
        """The demonstration files or folders it was trained on (none recorded: empty)."""
        return tuple(str(s) for s in self.record.get("sources") or ())

    def with_samples(self, behavior: str, samples: Mapping[str, int]) -> Training:
        """The record with `behavior`'s sample counts replaced."""
        record = cast(dict[str, Any], thaw(self.record))
        record.setdefault("samples", {})[behavior] = thaw(samples)
        return Training(freeze(record))

    def to_json(self) -> dict[str, Any]:
        return cast(dict[str, Any], thaw(self.record))


@dataclass(frozen=True, slots=True)
class LibraryData:
    """A whole compiled or trained library (docs/library-format.md)."""

    format: str
    schema_version: int
    kind: str  # compiled | trained
    hitabc_version: str
    sources: tuple[str, ...]
    agent_types: Mapping[str, AgentType]
    controllers: Mapping[str, Controller]
    targets: Mapping[str, Target]
    targets_used: tuple[str, ...]
    target_kinds: tuple[str, ...]
    behaviors: Mapping[str, Behavior]
    aliases: Mapping[str, Alias]
    joints: Mapping[str, Joint]
    group_features: Mapping[str, GroupFeature]
    #: entry behavior name -> instance id
    entries: Mapping[str, int]
    instances: tuple[Instance, ...]
    training: Training | None = field(default=None, metadata=OPTIONAL)
    #: scenario name -> scenario (None: the library has no `scenarios` section)
    scenarios: Mapping[str, Scenario] | None = field(default=None, metadata=OPTIONAL)

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> LibraryData:
        """Build from a document that loading has checked (hitabc.library.files)."""
        from hitabc.library.scenario_data import Scenario  # its module imports this one

        training = doc.get("training")
        scenarios = doc.get("scenarios")
        return cls(
            format=doc["format"],
            schema_version=doc["schema_version"],
            kind=doc["kind"],
            hitabc_version=doc["hitabc_version"],
            sources=_names(doc["sources"]),
            agent_types=_map(doc["agent_types"], AgentType.from_json),
            controllers=_map(doc["controllers"], Controller.from_json),
            targets=_map(doc["targets"], Target.from_json),
            targets_used=_names(doc["targets_used"]),
            target_kinds=_names(doc["target_kinds"]),
            behaviors=_map(doc["behaviors"], Behavior.from_json),
            aliases=_map(doc["aliases"], Alias.from_json),
            joints=_map(doc["joints"], Joint.from_json),
            group_features=_map(doc["group_features"], GroupFeature.from_json),
            entries=MappingProxyType(dict(doc["entries"])),
            instances=tuple(Instance.from_json(i) for i in doc["instances"]),
            training=None if training is None else Training(freeze(training)),
            scenarios=None if scenarios is None else _map(scenarios, Scenario.from_json),
        )

    def to_json(self) -> dict[str, Any]:
        """The library's JSON document (what `from_json` reads back to an equal object)."""
        return _dataclass_json(self)

    def __reduce__(self) -> tuple[Any, ...]:
        # Read-only mappings do not pickle: a library travels to worker processes as its JSON.
        return (LibraryData.from_json, (self.to_json(),))

    def scenario_table(self) -> Mapping[str, Scenario]:
        """Every scenario by name (none when the library has no `scenarios` section)."""
        return self.scenarios if self.scenarios is not None else MappingProxyType({})

    def instance_of(self, entry: str) -> Instance | None:
        """The instance an entry behavior runs, or None for a name that is no entry."""
        iid = self.entries.get(entry)
        return None if iid is None else self.instances[iid]

    def iter_slots(self) -> Iterator[tuple[str, str, Slot]]:
        """(behavior, state, slot) of every transition slot, behaviors and states in order."""
        for name, b in self.behaviors.items():
            for state in b.states:
                slot = b.transitions.get(state)
                if slot is not None:
                    yield name, state, slot
