"""Learning transition functions from demonstrations: one classifier per (behavior, state),
fitted with scikit-learn and exported as plain arrays (never pickled), which
hitabc.runtime.learned evaluates over every agent in a state at once (docs/learning.md)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hitabc.core.limits import MAX_TREE_DEPTH
from hitabc.core.vocabulary import TRAINABLE_LEARNERS as LEARNERS
from hitabc.library.model import Behavior, Input
from hitabc.runtime.learned import transform_inputs


@dataclass(frozen=True)
class LearnOptions:
    """The learner's settings; those of the other learner are ignored."""

    max_depth: int | None = None  # tree: deepest split (None: grow until pure)
    min_samples_leaf: int = 1  # tree: fewest samples in a leaf
    k: int = 1  # knn: neighbours that vote
    #: tree: C4.5's error-based pruning at this confidence factor (0 < CF < 1, C4.5's default
    #: 0.25; smaller prunes more); None: the tree is not pruned
    prune: float | None = None

    def check(self) -> None:
        if self.prune is not None and not 0.0 < self.prune < 1.0:
            raise ValueError(
                f"prune (a confidence factor) must be between 0 and 1, not {self.prune}"
            )
        if self.max_depth is not None and self.max_depth < 1:
            raise ValueError(f"max_depth must be at least 1, not {self.max_depth}")
        if self.min_samples_leaf < 1:
            raise ValueError(f"min_samples_leaf must be at least 1, not {self.min_samples_leaf}")
        if self.k < 1:
            raise ValueError(f"k must be at least 1, not {self.k}")

    def for_learner(self, learner: str) -> dict[str, Any]:
        if learner == "tree":
            out: dict[str, Any] = {
                "criterion": "entropy",
                "max_depth": self.max_depth,
                "min_samples_leaf": self.min_samples_leaf,
            }
            if self.prune is not None:
                out["prune"] = self.prune
            return out
        if learner == "knn":
            return {"k": self.k}
        return {}


def options_for(behavior: Behavior, learner: str, options: LearnOptions) -> LearnOptions:
    """The options a behavior's transitions are learned with: its own `learner tree(prune:
    CF)` line (the library's "learner") over the ones given for every behavior."""
    own = behavior.learner
    if learner == "tree" and own is not None:
        return replace(options, prune=float(own.prune))
    return options


# -- inputs: what the learner sees of the feature vector ------------------------------------
def reads_of(behavior: Behavior, state: str) -> list[int] | None:
    """The indices of the features a state's transitions are learned from (its `reads`
    line), or None: all of the behavior's features."""
    names = behavior.reads_of(state)
    if names is None:
        return None
    return [behavior.features.index(name) for name in names]


def input_spec(
    feature_types: Sequence[str], use: Sequence[int] | None = None, learner: str = "knn"
) -> list[dict[str, Any]]:
    """How each feature enters the learner; flags and numbers are read as they are. An angle
    (degrees, wrapping at +-180) enters k-NN as (cos, sin), so that no distance is fooled by
    the wrap; it enters a tree as the signed angle and as the same angle in [0, 360) ("turn"),
    so that every split is one arc of the circle, whichever side of it: a split on a cosine
    alone cannot tell +a from -a (an echelon's +135 from the mirrored -135), one on a sine
    alone a from 180 - a. An arc across +-180 is two splits on the turn, one across 0 two on
    the signed angle. `use`: only the features of these indices (a state's `reads`)."""
    inputs: list[dict[str, Any]] = []
    for i, ftype in enumerate(feature_types):
        if use is not None and i not in use:
            continue
        if ftype == "angle" and learner == "tree":
            inputs += [
                {"feature": i, "transform": "identity"},
                {"feature": i, "transform": "turn"},
            ]
        elif ftype == "angle":
            inputs += [{"feature": i, "transform": "cos"}, {"feature": i, "transform": "sin"}]
        else:
            inputs.append({"feature": i, "transform": "identity"})
    return inputs


# -- fitting --------------------------------------------------------------------------------
def fit_slot(
    X: np.ndarray,
    next_states: Sequence[str],
    states: Sequence[str],
    feature_types: Sequence[str],
    learner: str = "tree",
    options: LearnOptions | None = None,
    seed: int = 0,
    use: Sequence[int] | None = None,
) -> dict[str, Any]:
    """The trained slot for one state: X (n, features), the demonstrated next state of each
    row; `states` orders the classes (the behavior's states, Start first); `use` the
    features the state reads (None: all)."""
    options = options or LearnOptions()
    options.check()
    if learner not in LEARNERS:
        raise ValueError(f"unknown learner {learner!r}; choose one of {', '.join(LEARNERS)}")
    X = np.asarray(X, dtype=np.float64)
    if len(next_states) == 0 or len(X) != len(next_states):
        raise ValueError("a slot needs at least one sample and one next state per row")
    if X.ndim != 2 or X.shape[1] != len(feature_types) or not np.all(np.isfinite(X)):
        raise ValueError(
            f"X must be finite numbers, one column per feature "
            f"({len(feature_types)}), not of shape {X.shape}"
        )
    seen = set(next_states)
    classes = [s for s in states if s in seen]
    if len(classes) != len(seen):
        raise ValueError(f"next states {sorted(seen - set(classes))} are not states")
    y = np.array([classes.index(s) for s in next_states], dtype=np.intp)
    inputs = input_spec(feature_types, use, learner)
    slot: dict[str, Any] = {
        "source": "trained",
        "classes": classes,
        "inputs": inputs,
        "samples": len(y),
    }
    if not inputs:  # nothing to tell the samples apart: the most frequent next state
        counts = np.bincount(y, minlength=len(classes))
        slot.update(classes=[classes[int(np.argmax(counts))]])
    if len(slot["classes"]) == 1:
        return {**slot, "learner": "constant", "options": {}}
    Z = transform_inputs(X, [Input.from_json(i) for i in inputs])
    arrays = _fit_tree(Z, y, options, seed) if learner == "tree" else _fit_knn(Z, y, options)
    return {**slot, "learner": learner, "options": options.for_learner(learner), **arrays}


def _fit_tree(Z: np.ndarray, y: np.ndarray, options: LearnOptions, seed: int) -> dict[str, Any]:
    from sklearn.tree import DecisionTreeClassifier  # only training pays for the import

    model = DecisionTreeClassifier(
        criterion="entropy",
        max_depth=options.max_depth or MAX_TREE_DEPTH,  # no deeper than a library may hold
        min_samples_leaf=options.min_samples_leaf,
        random_state=seed,
    ).fit(Z, y)
    arrays = export_tree(model)
    if options.prune is not None:
        arrays = prune_tree(arrays, _node_counts(model), options.prune)
    return arrays


def _node_counts(model: Any) -> np.ndarray:
    """(nodes, classes) sample counts per node (scikit-learn may store fractions)."""
    t = model.tree_
    value = t.value[:, 0, :]
    totals = value.sum(axis=1, keepdims=True)
    return np.rint(value / np.where(totals > 0, totals, 1.0) * t.n_node_samples[:, None])


def c45_error(errors: float, n: float, cf: float) -> float:
    """C4.5's pessimistic estimate of the errors among n samples of which `errors` are
    misclassified: n times the upper limit of the binomial confidence interval at level cf."""
    from scipy.stats import beta  # scikit-learn's own dependency

    if n <= 0:
        return 0.0
    if errors >= n:
        return float(n)
    return float(n * beta.ppf(1.0 - cf, errors + 1, n - errors))


def prune_tree(arrays: dict[str, Any], counts: np.ndarray, cf: float) -> dict[str, Any]:
    """C4.5's error-based pruning (without subtree raising): bottom up, a subtree whose
    estimated errors are no fewer than those of a leaf in its place becomes that leaf. The
    arrays keep only the nodes still reachable, in the same order."""
    left, right = list(arrays["children_left"]), list(arrays["children_right"])

    def estimate(node: int) -> float:
        leaf = c45_error(
            float(counts[node].sum() - counts[node].max()), float(counts[node].sum()), cf
        )
        if left[node] < 0:
            return leaf
        subtree = estimate(left[node]) + estimate(right[node])
        if leaf <= subtree + 1e-9:
            left[node] = right[node] = -1
            return leaf
        return subtree

    estimate(0)
    keep: list[int] = []
    stack = [0]
    while stack:
        node = stack.pop()
        keep.append(node)
        if left[node] >= 0:
            stack += [right[node], left[node]]
    keep.sort()
    new = {old: i for i, old in enumerate(keep)}
    out = {
        key: [arrays[key][k] for k in keep]
        for key in ("feature", "threshold", "node_class", "node_samples")
    }
    out["children_left"] = [new[left[k]] if left[k] >= 0 else -1 for k in keep]
    out["children_right"] = [new[right[k]] if right[k] >= 0 else -1 for k in keep]
    out["feature"] = [
        f if out["children_left"][i] >= 0 else -1 for i, f in enumerate(out["feature"])
    ]
    out["threshold"] = [
        t if out["children_left"][i] >= 0 else 0.0 for i, t in enumerate(out["threshold"])
    ]
    return out


def export_tree(model: Any) -> dict[str, Any]:
    """A fitted DecisionTreeClassifier as plain lists. Leaves have children -1, feature -1
    and threshold 0; node_class is each node's majority class (at a leaf, its answer)."""
    t = model.tree_
    leaf = t.children_left < 0
    # The model's classes_ are the indices 0..C-1 it was fitted on, in order.
    node_class = np.asarray(model.classes_)[np.argmax(t.value[:, 0, :], axis=1)]
    return {
        "children_left": [int(v) for v in t.children_left],
        "children_right": [int(v) for v in t.children_right],
        "feature": [-1 if is_leaf else int(f) for f, is_leaf in zip(t.feature, leaf, strict=True)],
        "threshold": [
            0.0 if is_leaf else float(v) for v, is_leaf in zip(t.threshold, leaf, strict=True)
        ],
        "node_class": [int(c) for c in node_class],
        "node_samples": [int(n) for n in t.n_node_samples],
    }


def _standardise(Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    mean = Z.mean(axis=0)
    scale = Z.std(axis=0)
    scale[scale == 0] = 1.0  # a constant input neither helps nor hurts a distance
    return mean, scale


def _fit_knn(Z: np.ndarray, y: np.ndarray, options: LearnOptions) -> dict[str, Any]:
    mean, scale = _standardise(Z)
    return {
        "k": min(options.k, len(y)),
        "mean": [float(v) for v in mean],
        "scale": [float(v) for v in scale],
        "points": [[float(v) for v in row] for row in Z],
        "labels": [int(v) for v in y],
    }
