"""The library as typed, immutable objects: what every phase after the compiler reads.

A `LibraryData` is built once from JSON that loading has already checked (the schema, then the
meaning: hitabc.library.files), and written back to the same JSON by `to_json`. Every object
is a frozen dataclass with slots; sequences are tuples and mappings read-only
(`types.MappingProxyType`), so a library cannot change under a reader: training makes a new
one (`dataclasses.replace`). The field names are those of docs/library-format.md."""

from __future__ import annotations

import dataclasses
import enum
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypeVar, cast

if TYPE_CHECKING:
    from hitabc.library.scenario_data import Scenario

#: JSON as read-only values: tuples for arrays, read-only mappings for objects.
Frozen = Any

T = TypeVar("T")

#: A field left out of the JSON when it holds None (a key some objects have and others not).
OPTIONAL: Mapping[str, Any] = MappingProxyType({"omit_none": True})


def freeze(value: Any) -> Frozen:
    """JSON (dicts, lists, scalars) as read-only values."""
    if isinstance(value, dict):
        return MappingProxyType({k: freeze(v) for k, v in value.items()})
    if isinstance(value, list):
        return tuple(freeze(v) for v in value)
    return value


def thaw(value: Any) -> Any:
    """The JSON of a value: dataclasses, tuples and read-only mappings back to plain data."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return value.to_json()  # type: ignore[attr-defined]  # every library class has one
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, Mapping):
        return {k: thaw(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [thaw(v) for v in value]
    return value


def _dataclass_json(obj: Any) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if value is None and f.metadata.get("omit_none"):
            continue
        out[f.metadata.get("key", f.name)] = thaw(value)
    return out


def _map(doc: Mapping[str, Any], build: Callable[[Any], T]) -> Mapping[str, T]:
    return MappingProxyType({k: build(v) for k, v in doc.items()})


def _names(values: Any) -> tuple[str, ...]:
    return tuple(str(v) for v in values)


class _Json:
    """What every library object shares: its JSON form."""

    __slots__ = ()

    def to_json(self) -> dict[str, Any]:
        return _dataclass_json(self)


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
class Rule(_Json):
    """An authored rule: go `to` a state when the condition holds (None: always)."""

    to: str
    when: Frozen  # the condition tree of docs/library-format.md, read-only

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Rule:
        return cls(doc["to"], freeze(doc.get("when")))


#: The fields every trained slot has; the rest are the learner's arrays (`Slot.model`).
_TRAINED_FIELDS = ("source", "classes", "inputs", "samples", "learner", "options", "replaces")


@dataclass(frozen=True, slots=True)
class Input(_Json):
    """One input of a learner: a feature (by index) as it is, or an angle's cos or sin."""

    feature: int
    transform: str  # identity | cos | sin

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Input:
        return cls(doc["feature"], doc["transform"])


@dataclass(frozen=True, slots=True)
class Slot:
    """The transition function of one state of a behavior: to be learned (`learn`), written
    in the spec (`authored`, with rules) or learned (`trained`, with a learner's model).
    The schema requires of a trained slot only its learner and classes; what else it holds
    is the learner's (the fields below are those hitabc's learners write)."""

    source: str  # learn | authored | trained
    rules: tuple[Rule, ...] = ()
    learner: str = ""  # constant | tree | knn | a learner of a plug-in
    classes: tuple[str, ...] = ()
    inputs: tuple[Input, ...] | None = None
    samples: int | None = None
    options: Mapping[str, Frozen] | None = None
    #: The learner's arrays (a tree's nodes, a kNN's points), read-only.
    model: Mapping[str, Frozen] = field(default_factory=lambda: MappingProxyType({}))
    #: The authored slot a trained one replaced (kept so retraining starts from the spec).
    replaces: Slot | None = None

    @property
    def trained(self) -> bool:
        return self.source == "trained"

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Slot:
        source = doc["source"]
        if source == "learn":
            return cls(source)
        if source == "authored":
            return cls(source, rules=tuple(Rule.from_json(r) for r in doc["rules"]))
        inputs, options, replaces = doc.get("inputs"), doc.get("options"), doc.get("replaces")
        return cls(
            source,
            learner=doc["learner"],
            classes=_names(doc["classes"]),
            inputs=None if inputs is None else tuple(Input.from_json(i) for i in inputs),
            samples=doc.get("samples"),
            options=None if options is None else freeze(options),
            model=freeze({k: v for k, v in doc.items() if k not in _TRAINED_FIELDS}),
            replaces=None if replaces is None else cls.from_json(replaces),
        )

    def to_json(self) -> dict[str, Any]:
        if self.source == "learn":
            return {"source": "learn"}
        if self.source == "authored":
            return {"source": "authored", "rules": [r.to_json() for r in self.rules]}
        out: dict[str, Any] = {
            "source": self.source,
            "learner": self.learner,
            "classes": list(self.classes),
            **thaw(self.model),
        }
        for key in ("inputs", "samples", "options", "replaces"):
            value = getattr(self, key)
            if value is not None:
                out[key] = thaw(value)
        return out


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
class Joint(_Json):
    """A joint behavior: what each group of the controller does (None: it continues)."""

    controller: str
    params: tuple[str, ...]
    members: tuple[str | None, ...]
    requires: tuple[Frozen, ...]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Joint:
        return cls(
            doc["controller"], _names(doc["params"]), tuple(doc["members"]), freeze(doc["requires"])
        )


@dataclass(frozen=True, slots=True)
class GroupFeature(_Json):
    controller: str
    params: tuple[str, ...]
    scope: str
    aggregator: str
    feature: str

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> GroupFeature:
        return cls(
            doc["controller"],
            _names(doc["params"]),
            doc["scope"],
            doc["aggregator"],
            doc["feature"],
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
