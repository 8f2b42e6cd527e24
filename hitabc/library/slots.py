"""A behavior's transition slots as typed objects: authored rules over typed conditions,
and trained slots with the learner's inputs and typed arrays (docs/library-format.md)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from hitabc.library.base import Frozen, _Json, _names, freeze, thaw
from hitabc.library.nodes import (
    ARRAYS,
    Arrays,
    Condition,
    KnnArrays,
    TreeArrays,
    condition_from_json,
)


@dataclass(frozen=True, slots=True)
class Rule(_Json):
    """An authored rule: go `to` a state when the condition holds (None: always)."""

    to: str
    when: Condition | None

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Rule:
        when = doc.get("when")
        return cls(doc["to"], None if when is None else condition_from_json(when))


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
    #: The learner's fields as written (what `to_json` writes back); read them as `arrays`.
    model: Mapping[str, Frozen] = field(default_factory=lambda: MappingProxyType({}))
    #: The authored slot a trained one replaced (kept so retraining starts from the spec).
    replaces: Slot | None = None
    #: The learner's arrays, typed (a tree's nodes, k-NN's points), built from `model`; None
    #: for a constant or a plug-in learner's slot.
    arrays: Arrays | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        kind = ARRAYS.get(self.learner)
        if self.arrays is None and kind is not None and all(k in self.model for k in kind.KEYS):
            object.__setattr__(self, "arrays", kind.from_json(self.model))

    @property
    def trained(self) -> bool:
        return self.source == "trained"

    @property
    def tree(self) -> TreeArrays | None:
        """A tree learner's nodes (None for any other slot)."""
        return self.arrays if isinstance(self.arrays, TreeArrays) else None

    @property
    def knn(self) -> KnnArrays | None:
        """A k-NN learner's points (None for any other slot)."""
        return self.arrays if isinstance(self.arrays, KnnArrays) else None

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
