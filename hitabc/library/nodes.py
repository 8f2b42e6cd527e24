"""The typed nodes inside a library's slots: authored conditions (a constant, a feature by
index, an operator over operands) and the arrays a learner exports (a decision tree's nodes,
k-NN's points). Built once when a library is loaded, from JSON its checks have passed
(hitabc.library.slot_checks); `to_json` gives the same JSON back."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar


@dataclass(frozen=True, slots=True)
class Const:
    """A number (kept as written, an int or a float)."""

    value: float

    def to_json(self) -> dict[str, Any]:
        return {"const": self.value}


@dataclass(frozen=True, slots=True)
class FeatureAt:
    """The value of a feature, by its index in the behavior's (or test's) features."""

    index: int

    def to_json(self) -> dict[str, Any]:
        return {"feature": self.index}


@dataclass(frozen=True, slots=True)
class Op:
    """An operator over one operand (not, neg) or two (+ - * / < <= > >= == != and or)."""

    op: str
    args: tuple[Condition, ...]

    def to_json(self) -> dict[str, Any]:
        return {"op": self.op, "args": [a.to_json() for a in self.args]}


#: An authored condition (docs/library-format.md, "expr").
Condition = Const | FeatureAt | Op


def condition_from_json(doc: Mapping[str, Any]) -> Condition:
    """The typed tree of a checked condition; deep trees are built without recursion."""
    built: dict[int, Condition] = {}
    stack: list[tuple[Mapping[str, Any], bool]] = [(doc, False)]
    while stack:
        node, expanded = stack.pop()
        if "const" in node:
            built[id(node)] = Const(node["const"])
        elif "feature" in node:
            built[id(node)] = FeatureAt(node["feature"])
        elif expanded:
            built[id(node)] = Op(node["op"], tuple(built[id(a)] for a in node["args"]))
        else:
            stack.append((node, True))
            stack.extend((a, False) for a in node["args"])
    return built[id(doc)]


# -- conditions back as spec text ----------------------------------------------------------
_PRECEDENCE = {
    "or": 1,
    "and": 2,
    "not": 3,
    "<": 4,
    "<=": 4,
    ">": 4,
    ">=": 4,
    "==": 4,
    "!=": 4,
    "+": 5,
    "-": 5,
    "*": 6,
    "/": 6,
    "neg": 7,
}


def _number(value: float) -> str:
    f = float(value)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def condition_text(expr: Condition, features: Sequence[str]) -> str:
    """An authored condition back as spec text over the behavior's feature labels, with only
    the parentheses the precedence needs."""
    if isinstance(expr, Const):
        return _number(expr.value)
    if isinstance(expr, FeatureAt):
        return features[expr.index]
    op, args = expr.op, expr.args
    prec = _PRECEDENCE[op]
    if op in ("not", "neg"):
        inner = _operand(args[0], features, prec, tight=False)
        return f"not {inner}" if op == "not" else f"-{inner}"
    # Chains are left-nested as the parser builds them; comparisons do not chain at all.
    left = _operand(args[0], features, prec, tight=prec == 4)
    right = _operand(args[1], features, prec, tight=True)
    return f"{left} {op} {right}"


def _operand(expr: Condition, features: Sequence[str], parent: int, tight: bool) -> str:
    text = condition_text(expr, features)
    prec = _PRECEDENCE.get(expr.op, 8) if isinstance(expr, Op) else 8
    return f"({text})" if prec < parent or (tight and prec == parent) else text


# -- a learner's arrays ----------------------------------------------------------------------
def _ints(values: Any) -> tuple[int, ...]:
    # As written, not converted: the library's checks (and the runtime's) see what was there.
    return tuple(values)


@dataclass(frozen=True, slots=True)
class TreeArrays:
    """A decision tree as parallel arrays, one entry per node (scikit-learn's numbering: a
    child comes after its parent). A leaf has children -1 and answers `node_class`; an inner
    node sends an input <= `threshold` left."""

    children_left: tuple[int, ...]
    children_right: tuple[int, ...]
    feature: tuple[int, ...]
    threshold: tuple[float, ...]
    node_class: tuple[int, ...]
    #: the training samples that reached each node (None: not recorded)
    node_samples: tuple[int, ...] | None = None

    KEYS: ClassVar[tuple[str, ...]] = (
        "children_left",
        "children_right",
        "feature",
        "threshold",
        "node_class",
    )

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> TreeArrays:
        samples = doc.get("node_samples")
        return cls(
            _ints(doc["children_left"]),
            _ints(doc["children_right"]),
            _ints(doc["feature"]),
            tuple(doc["threshold"]),
            _ints(doc["node_class"]),
            None if samples is None else _ints(samples),
        )

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {k: list(getattr(self, k)) for k in self.KEYS}
        if self.node_samples is not None:
            out["node_samples"] = list(self.node_samples)
        return out


@dataclass(frozen=True, slots=True)
class KnnArrays:
    """k-NN's memory: the standardised inputs' mean and scale, the sample points (one row
    of inputs each, unstandardised) and their class indices, and k."""

    k: int
    points: tuple[tuple[float, ...], ...]
    labels: tuple[int, ...]
    mean: tuple[float, ...]
    scale: tuple[float, ...]

    KEYS: ClassVar[tuple[str, ...]] = ("k", "points", "labels", "mean", "scale")

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> KnnArrays:
        return cls(
            doc["k"],
            tuple(tuple(row) for row in doc["points"]),
            _ints(doc["labels"]),
            tuple(doc["mean"]),
            tuple(doc["scale"]),
        )

    def to_json(self) -> dict[str, Any]:
        return {
            "k": self.k,
            "points": [list(row) for row in self.points],
            "labels": list(self.labels),
            "mean": list(self.mean),
            "scale": list(self.scale),
        }


#: A learner's arrays of one trained slot, by learner (a plug-in learner's stay untyped).
Arrays = TreeArrays | KnnArrays
ARRAYS: Mapping[str, type[TreeArrays] | type[KnnArrays]] = {"tree": TreeArrays, "knn": KnnArrays}
