"""Running learned transition functions: a trained slot's plain arrays (a decision tree or
k-NN points, docs/learning.md) evaluated with numpy over every agent in that state at once.
The learners that write these arrays live in hitabc.learning.learners."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hitabc.core.vocabulary import TRANSFORMS
from hitabc.library.model import Input, Slot
from hitabc.library.nodes import KnnArrays, TreeArrays
from hitabc.runtime.jit import KERNEL_MIN_AGENTS, kernel

#: f(X (k, features) float64) -> (k,) indices into the slot's "classes".
Predictor = Callable[[np.ndarray], np.ndarray]

#: Rows of a kNN query whose distances are computed at once, times the sample count.
KNN_CHUNK_CELLS = 1 << 22


def transform_inputs(X: np.ndarray, inputs: Sequence[Input]) -> np.ndarray:
    """The (k, inputs) matrix a classifier reads, from the (k, features) feature matrix."""
    X = np.asarray(X, dtype=np.float64)
    out = np.empty((X.shape[0], len(inputs)), dtype=np.float64)
    for j, spec in enumerate(inputs):
        column = X[:, spec.feature]
        transform = spec.transform
        if transform == "cos":
            column = np.cos(np.deg2rad(column))
        elif transform == "sin":
            column = np.sin(np.deg2rad(column))
        elif transform == "turn":
            column = np.mod(column, 360.0)
        elif transform != "identity":
            raise ValueError(f"unknown input transform {transform!r}")
        out[:, j] = column
    return out


# -- predicting -----------------------------------------------------------------------------
def predictor_from_slot(slot: Slot) -> Predictor:
    """The vectorised predictor of a trained slot; raises ValueError when the slot's arrays
    are inconsistent, so a corrupt library cannot index out of range or loop. (A learner's
    JSON output is a slot too: `Slot.from_json`.)"""
    if slot.source != "trained":
        raise ValueError(f"not a trained slot (source {slot.source!r})")
    if not slot.classes:
        raise ValueError("a trained slot needs a non-empty list of classes")
    inputs = _checked_inputs(slot.inputs)
    learner = slot.learner
    if learner == "constant":
        return _constant_predictor()
    if learner == "tree":
        if slot.tree is None:
            raise ValueError("a tree slot needs its node arrays")
        return _tree_predictor(slot.tree, inputs, len(slot.classes))
    if learner == "knn":
        if slot.knn is None:
            raise ValueError("a kNN slot needs its points, labels, mean, scale and k")
        return _knn_predictor(slot.knn, inputs, len(slot.classes))
    raise ValueError(f"unknown learner {learner!r}")


def features_read(slot: Slot) -> tuple[int, ...] | None:
    """The feature columns a trained slot's predictor reads (None: any): a tree those its
    splits test, a constant none, k-NN all its inputs. Call on a slot predictor_from_slot
    has accepted."""
    inputs = slot.inputs or ()
    if slot.learner == "constant":
        return ()
    if slot.learner == "tree" and slot.tree is not None:
        tree = slot.tree
        split = [f for f, child in zip(tree.feature, tree.children_left, strict=True) if child >= 0]
        return tuple(sorted({inputs[f].feature for f in split}))
    if slot.learner == "knn":
        return tuple(sorted({spec.feature for spec in inputs}))
    return None


def _checked_inputs(inputs: Sequence[Input] | None) -> list[Input]:
    if inputs is None:
        raise ValueError("a trained slot needs its inputs")
    for spec in inputs:
        feature = spec.feature
        if not _is_int(feature) or feature < 0 or spec.transform not in TRANSFORMS:
            raise ValueError(f"bad input {spec!r}")
    return list(inputs)


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _constant_predictor() -> Predictor:
    def predict(X: np.ndarray) -> np.ndarray:
        return np.zeros(len(X), dtype=np.intp)

    return predict


def _int_array(values: Sequence[int], key: str, n: int | None = None) -> np.ndarray:
    if not all(map(_is_int, values)):
        raise ValueError(f"'{key}' must be a list of integers")
    if n is not None and len(values) != n:
        raise ValueError(f"'{key}' has {len(values)} entries, expected {n}")
    return np.array(values, dtype=np.intp).reshape(len(values))


def _float_array(values: Sequence[Any], key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(values, dtype=np.float64)
    except (TypeError, ValueError) as e:  # ragged rows, or not numbers
        raise ValueError(f"'{key}' must be finite numbers of shape {shape}") from e
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ValueError(f"'{key}' must be finite numbers of shape {shape}")
    return a


def _tree_depth(
    left: np.ndarray,
    right: np.ndarray,
    feature: np.ndarray,
    node_class: np.ndarray,
    n_inputs: int,
    n_classes: int,
) -> int:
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


def _tree_predictor(tree: TreeArrays, inputs: list[Input], n_classes: int) -> Predictor:
    left = _int_array(tree.children_left, "children_left")
    n = len(left)
    right = _int_array(tree.children_right, "children_right", n)
    feature = _int_array(tree.feature, "feature", n)
    node_class = _int_array(tree.node_class, "node_class", n)
    threshold = _float_array(tree.threshold, "threshold", (n,))
    depth = _tree_depth(left, right, feature, node_class, len(inputs), n_classes)
    split_on = np.maximum(feature, 0)  # leaves read input 0 and ignore it
    walk = _row_walker(left, right, split_on, threshold, node_class)

    def predict(X: np.ndarray) -> np.ndarray:
        # The tree was fitted on float32 copies of the inputs; compare the same values.
        Z = transform_inputs(X, inputs).astype(np.float32)
        if len(Z) <= WALK_ROWS_MAX:
            return walk(Z)
        if len(Z) >= KERNEL_MIN_AGENTS:
            out = np.empty(len(Z), dtype=node_class.dtype)
            walk_tree(Z, left, right, split_on, threshold, node_class, out)
            return out
        node = np.zeros(len(Z), dtype=np.intp)
        rows = np.arange(len(Z))
        for _ in range(depth):  # one level of the tree for every row at once
            go_left = Z[rows, split_on[node]] <= threshold[node]
            step = np.where(go_left, left[node], right[node])
            node = np.where(left[node] >= 0, step, node)
        return node_class[node]

    return predict


#: Trees answer this few rows by walking each row down in Python: a dozen rows of a tree a
#: few levels deep take a few microseconds that way, a level-at-a-time numpy walk tens.
WALK_ROWS_MAX = 16


@kernel
def walk_tree(  # pragma: no cover - compiled
    Z: np.ndarray,
    left: np.ndarray,
    right: np.ndarray,
    split_on: np.ndarray,
    threshold: np.ndarray,
    node_class: np.ndarray,
    out: np.ndarray,
) -> None:
    """The tree's class of each row of Z (float32) into out, each row walked down from the
    root; a float32 input compares with a float64 threshold as numpy compares them (both
    exactly as doubles). Rows of at least KERNEL_MIN_AGENTS (a world that runs kernels)."""
    for r in range(len(Z)):
        node = 0
        while left[node] >= 0:
            go_left = np.float64(Z[r, split_on[node]]) <= threshold[node]
            node = left[node] if go_left else right[node]
        out[r] = node_class[node]


def _row_walker(
    left: np.ndarray,
    right: np.ndarray,
    split_on: np.ndarray,
    threshold: np.ndarray,
    node_class: np.ndarray,
) -> Callable[[np.ndarray], np.ndarray]:
    """The tree's classes for a few rows, each walked down from the root as Python floats:
    float32 inputs and float64 thresholds compare as in numpy (both exactly as doubles)."""
    lt, rt, sp = left.tolist(), right.tolist(), split_on.tolist()
    th, cls = threshold.tolist(), node_class.tolist()

    def walk(Z: np.ndarray) -> np.ndarray:
        out = []
        for z in Z.tolist():
            node = 0
            while lt[node] >= 0:
                node = lt[node] if z[sp[node]] <= th[node] else rt[node]
            out.append(cls[node])
        return np.array(out, dtype=node_class.dtype)

    return walk


def _knn_predictor(knn: KnnArrays, inputs: list[Input], n_classes: int) -> Predictor:
    labels = _int_array(knn.labels, "labels")
    n, m = len(labels), len(inputs)
    if n == 0 or np.any((labels < 0) | (labels >= n_classes)):
        raise ValueError("kNN labels must be class indices, at least one")
    points = _float_array(knn.points, "points", (n, m))
    mean = _float_array(knn.mean, "mean", (m,))
    scale = _float_array(knn.scale, "scale", (m,))
    k = knn.k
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
            out[start : start + chunk] = _knn_vote(
                Q[start : start + chunk], P, labels, k, n_classes
            )
        return out

    return predict


def _knn_vote(
    Q: np.ndarray, P: np.ndarray, labels: np.ndarray, k: int, n_classes: int
) -> np.ndarray:
    """Majority class of the k nearest samples; equal distances go to the earlier sample,
    equal votes to the earlier class."""
    d = ((Q[:, None, :] - P[None, :, :]) ** 2).sum(axis=2)
    nearest = np.argsort(d, axis=1, kind="stable")[:, :k]
    votes = (labels[nearest][:, :, None] == np.arange(n_classes)).sum(axis=1)
    return np.argmax(votes, axis=1).astype(np.intp)
