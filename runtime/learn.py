"""Learning transition functions from demonstrations, and running them: one classifier per
(behavior, state), fitted here with scikit-learn, exported as plain arrays (never pickled),
and evaluated with numpy over every agent in that state at once (docs/learning.md)."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

#: f(X (k, features) float64) -> (k,) indices into the slot's "classes".
Predictor = Callable[[np.ndarray], np.ndarray]

LEARNERS = ("tree", "knn")
TRANSFORMS = ("identity", "cos", "sin")
#: Rows of a kNN query whose distances are computed at once, times the sample count.
KNN_CHUNK_CELLS = 1 << 22


@dataclass(frozen=True)
class LearnOptions:
    """The learner's settings; those of the other learner are ignored."""

    max_depth: int | None = None  # tree: deepest split (None: grow until pure)
    min_samples_leaf: int = 1  # tree: fewest samples in a leaf
    k: int = 1  # knn: neighbours that vote

    def check(self) -> None:
        if self.max_depth is not None and self.max_depth < 1:
            raise ValueError(f"max_depth must be at least 1, not {self.max_depth}")
        if self.min_samples_leaf < 1:
            raise ValueError(f"min_samples_leaf must be at least 1, not {self.min_samples_leaf}")
        if self.k < 1:
            raise ValueError(f"k must be at least 1, not {self.k}")

    def for_learner(self, learner: str) -> dict[str, Any]:
        if learner == "tree":
            return {"criterion": "entropy", "max_depth": self.max_depth,
                    "min_samples_leaf": self.min_samples_leaf}
        if learner == "knn":
            return {"k": self.k}
        return {}


# -- inputs: what the learner sees of the feature vector ------------------------------------
def reads_of(behavior: Mapping[str, Any], state: str) -> list[int] | None:
    """The indices of the features a state's transitions are learned from (its `reads`
    line), or None: all of the behavior's features."""
    names = behavior.get("reads", {}).get(state)
    if names is None:
        return None
    return [behavior["features"].index(name) for name in names]


def input_spec(feature_types: Sequence[str], use: Sequence[int] | None = None
               ) -> list[dict[str, Any]]:
    """Angles (degrees, wrapping at +-180) become (cos, sin) so that no split or distance
    is fooled by the wrap; flags and numbers are read as they are. `use`: only the features
    of these indices (a state's `reads`)."""
    inputs: list[dict[str, Any]] = []
    for i, ftype in enumerate(feature_types):
        if use is not None and i not in use:
            continue
        if ftype == "angle":
            inputs += [{"feature": i, "transform": "cos"}, {"feature": i, "transform": "sin"}]
        else:
            inputs.append({"feature": i, "transform": "identity"})
    return inputs


def transform_inputs(X: np.ndarray, inputs: Sequence[Mapping[str, Any]]) -> np.ndarray:
    """The (k, inputs) matrix a classifier reads, from the (k, features) feature matrix."""
    X = np.asarray(X, dtype=np.float64)
    out = np.empty((X.shape[0], len(inputs)), dtype=np.float64)
    for j, spec in enumerate(inputs):
        column = X[:, spec["feature"]]
        transform = spec["transform"]
        if transform == "cos":
            column = np.cos(np.deg2rad(column))
        elif transform == "sin":
            column = np.sin(np.deg2rad(column))
        elif transform != "identity":
            raise ValueError(f"unknown input transform {transform!r}")
        out[:, j] = column
    return out


# -- fitting --------------------------------------------------------------------------------
def fit_slot(X: np.ndarray, next_states: Sequence[str], states: Sequence[str],
             feature_types: Sequence[str], learner: str = "tree",
             options: LearnOptions | None = None, seed: int = 0,
             use: Sequence[int] | None = None) -> dict[str, Any]:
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
        raise ValueError(f"X must be finite numbers, one column per feature "
                         f"({len(feature_types)}), not of shape {X.shape}")
    seen = set(next_states)
    classes = [s for s in states if s in seen]
    if len(classes) != len(seen):
        raise ValueError(f"next states {sorted(seen - set(classes))} are not states")
    y = np.array([classes.index(s) for s in next_states], dtype=np.intp)
    inputs = input_spec(feature_types, use)
    slot: dict[str, Any] = {"source": "trained", "classes": classes, "inputs": inputs,
                            "samples": len(y)}
    if not inputs:  # nothing to tell the samples apart: the most frequent next state
        counts = np.bincount(y, minlength=len(classes))
        slot.update(classes=[classes[int(np.argmax(counts))]])
    if len(slot["classes"]) == 1:
        return {**slot, "learner": "constant", "options": {}}
    Z = transform_inputs(X, inputs)
    arrays = _fit_tree(Z, y, options, seed) if learner == "tree" else _fit_knn(Z, y, options)
    return {**slot, "learner": learner, "options": options.for_learner(learner), **arrays}


def _fit_tree(Z: np.ndarray, y: np.ndarray, options: LearnOptions, seed: int
              ) -> dict[str, Any]:
    from sklearn.tree import DecisionTreeClassifier  # only training pays for the import

    model = DecisionTreeClassifier(criterion="entropy", max_depth=options.max_depth,
                                   min_samples_leaf=options.min_samples_leaf,
                                   random_state=seed).fit(Z, y)
    return export_tree(model)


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
        "feature": [-1 if is_leaf else int(f) for f, is_leaf in zip(t.feature, leaf,
                                                                      strict=True)],
        "threshold": [0.0 if is_leaf else float(v) for v, is_leaf in zip(t.threshold, leaf,
                                                                         strict=True)],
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
    return {"k": min(options.k, len(y)), "mean": [float(v) for v in mean],
            "scale": [float(v) for v in scale],
            "points": [[float(v) for v in row] for row in Z], "labels": [int(v) for v in y]}


# -- predicting -----------------------------------------------------------------------------
def predictor_from_slot(slot: Mapping[str, Any]) -> Predictor:
    """The vectorised predictor of a trained slot; raises ValueError when the slot's arrays
    are inconsistent, so a corrupt library cannot index out of range or loop."""
    if slot.get("source") != "trained":
        raise ValueError(f"not a trained slot (source {slot.get('source')!r})")
    classes = slot["classes"]
    if not isinstance(classes, list) or not classes:
        raise ValueError("a trained slot needs a non-empty list of classes")
    inputs = _checked_inputs(slot["inputs"])
    learner = slot["learner"]
    if learner == "constant":
        return _constant_predictor()
    if learner == "tree":
        return _tree_predictor(slot, inputs, len(classes))
    if learner == "knn":
        return _knn_predictor(slot, inputs, len(classes))
    raise ValueError(f"unknown learner {learner!r}")


def _checked_inputs(inputs: Any) -> list[dict[str, Any]]:
    if not isinstance(inputs, list):
        raise ValueError("inputs must be a list")
    out = []
    for spec in inputs:
        feature, transform = spec["feature"], spec["transform"]
        if not isinstance(feature, int) or feature < 0 or transform not in TRANSFORMS:
            raise ValueError(f"bad input {spec!r}")
        out.append({"feature": feature, "transform": transform})
    return out


def _constant_predictor() -> Predictor:
    def predict(X: np.ndarray) -> np.ndarray:
        return np.zeros(len(X), dtype=np.intp)

    return predict


def _int_array(slot: Mapping[str, Any], key: str, n: int | None = None) -> np.ndarray:
    values = slot[key]
    if not isinstance(values, list) or any(isinstance(v, bool) or not isinstance(v, int)
                                           for v in values):
        raise ValueError(f"'{key}' must be a list of integers")
    if n is not None and len(values) != n:
        raise ValueError(f"'{key}' has {len(values)} entries, expected {n}")
    return np.array(values, dtype=np.intp).reshape(len(values))


def _float_array(slot: Mapping[str, Any], key: str, shape: tuple[int, ...]) -> np.ndarray:
    a = np.array(slot[key], dtype=np.float64)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"'{key}' must be finite numbers of shape {shape}")
    return a


def _tree_depth(left: np.ndarray, right: np.ndarray, feature: np.ndarray, node_class:
                np.ndarray, n_inputs: int, n_classes: int) -> int:
    """Check the tree's shape and return its depth. Every child comes after its parent (as
    scikit-learn numbers them), which rules out cycles."""
    n = len(left)
    if n == 0:
        raise ValueError("a tree needs at least one node")
    leaf = left < 0
    nodes = np.arange(n)
    if np.any(leaf != (right < 0)) or np.any(leaf & ((left != -1) | (right != -1))):
        raise ValueError("a node must have both children or none (-1)")
    inner = ~leaf
    if np.any(inner & ((left <= nodes) | (right <= nodes) | (left >= n) | (right >= n))):
        raise ValueError("a child must come after its parent and exist")
    if np.any(inner & ((feature < 0) | (feature >= n_inputs))):
        raise ValueError("a split reads an input that does not exist")
    if np.any((node_class < 0) | (node_class >= n_classes)):
        raise ValueError("a node's class is not one of the slot's classes")
    depth = np.zeros(n, dtype=np.intp)
    for i in np.flatnonzero(inner):  # parents before children: one pass finds every depth
        depth[left[i]] = depth[right[i]] = depth[i] + 1
    return int(depth.max())


def _tree_predictor(slot: Mapping[str, Any], inputs: list[dict[str, Any]], n_classes: int
                    ) -> Predictor:
    left = _int_array(slot, "children_left")
    n = len(left)
    right = _int_array(slot, "children_right", n)
    feature = _int_array(slot, "feature", n)
    node_class = _int_array(slot, "node_class", n)
    threshold = _float_array(slot, "threshold", (n,))
    depth = _tree_depth(left, right, feature, node_class, len(inputs), n_classes)
    split_on = np.maximum(feature, 0)  # leaves read input 0 and ignore it

    def predict(X: np.ndarray) -> np.ndarray:
        # The tree was fitted on float32 copies of the inputs; compare the same values.
        Z = transform_inputs(X, inputs).astype(np.float32)
        node = np.zeros(len(Z), dtype=np.intp)
        rows = np.arange(len(Z))
        for _ in range(depth):  # one level of the tree for every row at once
            go_left = Z[rows, split_on[node]] <= threshold[node]
            step = np.where(go_left, left[node], right[node])
            node = np.where(left[node] >= 0, step, node)
        return node_class[node]

    return predict


def _knn_predictor(slot: Mapping[str, Any], inputs: list[dict[str, Any]], n_classes: int
                   ) -> Predictor:
    labels = _int_array(slot, "labels")
    n, m = len(labels), len(inputs)
    if n == 0 or np.any((labels < 0) | (labels >= n_classes)):
        raise ValueError("kNN labels must be class indices, at least one")
    points = _float_array(slot, "points", (n, m))
    mean = _float_array(slot, "mean", (m,))
    scale = _float_array(slot, "scale", (m,))
    k = slot["k"]
    if isinstance(k, bool) or not isinstance(k, int) or not 1 <= k <= n:
        raise ValueError(f"k must be an integer from 1 to {n}")
    if np.any(scale <= 0):
        raise ValueError("kNN scales must be positive")
    P = (points - mean) / scale
    chunk = max(1, KNN_CHUNK_CELLS // n)

    def predict(X: np.ndarray) -> np.ndarray:
        Q = (transform_inputs(X, inputs) - mean) / scale
        out = np.empty(len(Q), dtype=np.intp)
        for start in range(0, len(Q), chunk):
            out[start:start + chunk] = _knn_vote(Q[start:start + chunk], P, labels, k,
                                                 n_classes)
        return out

    return predict


def _knn_vote(Q: np.ndarray, P: np.ndarray, labels: np.ndarray, k: int, n_classes: int
              ) -> np.ndarray:
    """Majority class of the k nearest samples; equal distances go to the earlier sample,
    equal votes to the earlier class."""
    d = ((Q[:, None, :] - P[None, :, :]) ** 2).sum(axis=2)
    nearest = np.argsort(d, axis=1, kind="stable")[:, :k]
    votes = (labels[nearest][:, :, None] == np.arange(n_classes)).sum(axis=1)
    return np.argmax(votes, axis=1).astype(np.intp)
