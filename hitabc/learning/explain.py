"""Reading transitions back to the trainer: each state's learned (or authored) transition as
if/else rules over the behavior's feature labels, and as labelled edges for the DOT renderer.
Works on the library's plain data; nothing here runs a classifier."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from hitabc.core.errors import Diagnostic, Span, UsageError
from hitabc.core.names import unknown_behavior
from hitabc.core.vocabulary import DONE
from hitabc.library.model import Input, LibraryData, Slot
from hitabc.library.nodes import Condition, TreeArrays
from hitabc.library.nodes import condition_text as spec_condition_text

#: (lower bound, upper bound) of a tree input along a path: the path holds lo < x <= hi.
Bounds = dict[int, tuple[float | None, float | None]]


# -- numbers and intervals --------------------------------------------------------------------
def _num(x: float) -> str:
    return f"{x:.6g}"


def _deg(x: float) -> str:
    return f"{x:.4g}"


def _acos(c: float) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, c))))


def _asin(s: float) -> float:
    return math.degrees(math.asin(min(1.0, max(-1.0, s))))


def _identity_text(name: str, ftype: str, lo: float | None, hi: float | None) -> str:
    if ftype == "flag":
        zero = (lo is None or lo < 0) and (hi is None or hi >= 0)
        one = (lo is None or lo < 1) and (hi is None or hi >= 1)
        if zero != one:
            return name if one else f"not {name}"
    if lo is not None and hi is not None:
        return f"{_num(lo)} < {name} <= {_num(hi)}"
    if hi is not None:
        return f"{name} <= {_num(hi)}"
    assert lo is not None, "an interval bounded on neither side is no condition"
    return f"{name} > {_num(lo)}"


def _cos_text(name: str, lo: float | None, hi: float | None) -> str:
    # cos is decreasing in |angle| on [0, 180]: lo < cos(a) <= hi <=> acos(hi) <= |a| < acos(lo)
    near, far = (_acos(hi) if hi is not None else None), (_acos(lo) if lo is not None else None)
    if near is not None and far is not None:
        return f"{_deg(near)} <= |{name}| < {_deg(far)}"
    if near is not None:
        return f"|{name}| >= {_deg(near)}"
    assert far is not None, "an interval bounded on neither side is no condition"
    return f"|{name}| < {_deg(far)}"


def _sin_text(name: str, lo: float | None, hi: float | None) -> str:
    """A one-sided sine bound as an arc of angles in (-180, 180]; two-sided ones stay as sin."""
    if lo is not None and hi is not None:
        return f"{_num(lo)} < sin({name}) <= {_num(hi)}"
    if hi is not None:  # sin(a) <= hi
        a = _asin(hi)
        if hi >= 0:
            return f"({name} <= {_deg(a)} or {name} >= {_deg(180 - a)})"
        return f"{_deg(-180 - a)} <= {name} <= {_deg(a)}"
    assert lo is not None  # sin(a) > lo
    a = _asin(lo)
    if lo >= 0:
        return f"{_deg(a)} < {name} < {_deg(180 - a)}"
    return f"({name} > {_deg(a)} or {name} < {_deg(-180 - a)})"


def _turn_text(name: str, lo: float | None, hi: float | None) -> str:
    """lo < (angle mod 360) <= hi as an arc of signed angles: one interval on either side of
    +-180, or two joined there when the arc crosses it."""
    if hi is not None and hi <= 180.0:
        left = f"{_deg(lo)} < {name}" if lo is not None else f"0 <= {name}"
        return f"{left} <= {_deg(hi)}"
    if lo is not None and lo >= 180.0:
        right = f"{name} <= {_deg(hi - 360.0)}" if hi is not None else f"{name} < 0"
        return f"{_deg(lo - 360.0)} < {right}"
    first = f"{name} > {_deg(lo)}" if lo is not None else f"{name} >= 0"
    second = f"{name} <= {_deg(hi - 360.0)}" if hi is not None else f"{name} < 0"
    return f"({first} or {second})"


def input_text(
    spec: Input,
    features: Sequence[str],
    feature_types: Sequence[str] | None,
    lo: float | None,
    hi: float | None,
) -> str:
    """The condition lo < input <= hi in the trainer's terms: angle inputs read as angles."""
    i = spec.feature
    name = features[i] if 0 <= i < len(features) else f"feature[{i}]"
    ftype = feature_types[i] if feature_types and 0 <= i < len(feature_types) else "number"
    transform = spec.transform
    if transform == "cos":
        return _cos_text(name, lo, hi)
    if transform == "sin":
        return _sin_text(name, lo, hi)
    if transform == "turn":
        return _turn_text(name, lo, hi)
    return _identity_text(name, ftype, lo, hi)


# -- decision trees ---------------------------------------------------------------------------
def _leaf_paths(tree: TreeArrays) -> list[tuple[int, Bounds]]:
    """Every leaf with the bounds its path puts on each input, in left-to-right order."""
    left, right = tree.children_left, tree.children_right
    out: list[tuple[int, Bounds]] = []
    stack: list[tuple[int, Bounds]] = [(0, {})]
    while stack:
        node, bounds = stack.pop()
        if left[node] < 0:
            out.append((node, bounds))
            continue
        j, t = tree.feature[node], tree.threshold[node]
        lo, hi = bounds.get(j, (None, None))
        stack.append((right[node], {**bounds, j: (t if lo is None else max(lo, t), hi)}))
        stack.append((left[node], {**bounds, j: (lo, t if hi is None else min(hi, t))}))
    return out


def _path_text(
    bounds: Bounds,
    inputs: Sequence[Input],
    features: Sequence[str],
    feature_types: Sequence[str] | None,
) -> str:
    parts = [
        input_text(inputs[j], features, feature_types, lo, hi)
        for j, (lo, hi) in sorted(bounds.items())
    ]
    return " and ".join(parts) if parts else "always"


def _tree_lines(
    slot: Slot,
    tree: TreeArrays,
    features: Sequence[str],
    feature_types: Sequence[str] | None,
    indent: int,
) -> list[str]:
    left, right = tree.children_left, tree.children_right
    inputs = slot.inputs or ()
    lines: list[str] = []
    stack: list[tuple[int, int] | str] = [(0, indent)]
    while stack:
        item = stack.pop()
        if isinstance(item, str):
            lines.append(item)
            continue
        node, depth = item
        pad = "  " * depth
        if left[node] < 0:
            n = tree.node_samples[node] if tree.node_samples is not None else None
            count = f"  ({n} sample{'s' if n != 1 else ''})" if n is not None else ""
            lines.append(f"{pad}-> {slot.classes[tree.node_class[node]]}{count}")
            continue
        spec, t = inputs[tree.feature[node]], tree.threshold[node]
        lines.append(f"{pad}if {input_text(spec, features, feature_types, None, t)}:")
        stack += [(right[node], depth + 1), f"{pad}else:", (left[node], depth + 1)]
    return lines


# -- authored rules -------------------------------------------------------------------------
def condition_text(expr: Condition | None, features: Sequence[str]) -> str:
    """An authored condition as spec text; no condition reads "always"."""
    return "always" if expr is None else spec_condition_text(expr, features)


# -- the two views ------------------------------------------------------------------------------
def transition_edges(
    slot: Slot,
    features: Sequence[str],
    feature_types: Sequence[str] | None = None,
    state: str | None = None,
) -> list[tuple[str, str]]:
    """(target state, condition) for each way out of a state: one edge per class of a trained
    slot, one per authored rule, none for a slot still to be learned. Given `state`, the
    edges that stay in it are left out."""
    edges = _edges(slot, features, feature_types)
    return edges if state is None else [(t, c) for t, c in edges if t != state]


def _edges(
    slot: Slot, features: Sequence[str], feature_types: Sequence[str] | None
) -> list[tuple[str, str]]:
    source = slot.source
    if source == "authored":
        return [(r.to, condition_text(r.when, features)) for r in slot.rules]
    if source != "trained":
        return []
    classes, learner = slot.classes, slot.learner
    if learner == "constant":
        return [(classes[0], "always")]
    if slot.knn is not None:
        knn = slot.knn
        return [
            (c, f"most of the {knn.k} nearest of {slot.samples} samples")
            for i, c in enumerate(classes)
            if i in knn.labels
        ]
    tree = _tree_of(slot)
    by_class: dict[int, list[str]] = {}
    for leaf, bounds in _leaf_paths(tree):
        by_class.setdefault(tree.node_class[leaf], []).append(
            _path_text(bounds, slot.inputs or (), features, feature_types)
        )
    edges = []
    for c in sorted(by_class):
        paths = by_class[c]
        text = paths[0] if len(paths) == 1 else " or ".join(f"({p})" for p in paths)
        edges.append((classes[c], text))
    return edges


def _tree_of(slot: Slot) -> TreeArrays:
    if slot.tree is None:
        raise ValueError(f"a {slot.learner} slot has no arrays this can read")
    return slot.tree


def slot_lines(
    state: str,
    slot: Slot,
    features: Sequence[str],
    feature_types: Sequence[str] | None = None,
) -> list[str]:
    """One state's transition as indented if/else lines."""
    source = slot.source
    if source == "learn":
        return [f"state {state}: not trained (no samples); stays in {state}"]
    if source == "authored":
        lines = [f"state {state}: authored rules, the first that holds wins"]
        lines += [f"  if {condition_text(r.when, features)} -> {r.to}" for r in slot.rules]
        return lines + [f"  otherwise stay in {state}"]
    learner, n = slot.learner, slot.samples
    samples = f"{n} sample{'s' if n != 1 else ''}"
    if learner == "constant":
        return [f"state {state}: always -> {slot.classes[0]}  (constant, {samples})"]
    if slot.knn is not None:
        labels = slot.knn.labels
        counts = ", ".join(f"{c} {labels.count(i)}" for i, c in enumerate(slot.classes))
        return [
            f"state {state}: k-nearest neighbours: goes to the next state most of the "
            f"{slot.knn.k} demonstrated samples nearest to the current features went to "
            f"(features standardised; {samples}: {counts})"
        ]
    return [
        f"state {state}: decision tree from {samples}",
        *_tree_lines(slot, _tree_of(slot), features, feature_types, 1),
    ]


def explain(library: LibraryData, behavior: str) -> str:
    """Every state of `behavior` with its transition as readable rules."""
    behaviors = library.behaviors
    if behavior not in behaviors:
        raise UsageError(
            Diagnostic(
                "E043",
                unknown_behavior(behavior, behaviors),
                Span("<command line>", 0, 0),
            )
        )
    b = behaviors[behavior]
    features, types = b.features, b.feature_types
    declared = ", ".join(f"{f} ({t})" for f, t in zip(features, types, strict=False))
    lines = [f"behavior {behavior}", f"  features: {declared or 'none'}"]
    training = library.training
    counts = training.samples.get(behavior) if training is not None else None
    if training is not None and isinstance(counts, Mapping) and counts:
        lines.append(
            f"  trained by {training.learner} (seed {training.seed}) "
            f"from {sum(counts.values())} samples"
        )
    for state in b.states:
        if state == DONE:
            continue  # Done returns to Start at once; it has no transition of its own
        slot = b.transitions.get(state, Slot("learn"))
        out = slot_lines(state, slot, features, types)
        reads = b.reads_of(state)
        if reads:  # the features the state's `reads` line allows
            out[0] += f"  [reads {', '.join(reads)}]"
        lines += ["  " + line for line in out]
    return "\n".join(lines) + "\n"
