"""Transition functions behind one interface: authored rules from the spec and trained
classifiers from a trained library both map a (k, F) feature matrix to next-state labels."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from hitabc.core.errors import LibraryError
from hitabc.library.model import Rule, Slot
from hitabc.library.nodes import Condition, Const, FeatureAt

#: f(X (k, F) float64) -> (k,) int: indices into the function's `labels`, or -1 for "stay".
Predict = Callable[[np.ndarray], np.ndarray]

_BINARY: dict[str, Callable[[np.ndarray, np.ndarray], np.ndarray]] = {
    "+": np.add,
    "-": np.subtract,
    "*": np.multiply,
    "<": np.less,
    "<=": np.less_equal,
    ">": np.greater,
    ">=": np.greater_equal,
    "==": np.equal,
    "!=": np.not_equal,
    "and": lambda a, b: (a != 0) & (b != 0),
    "or": lambda a, b: (a != 0) | (b != 0),
}


def _divide(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # Division by zero reads as 0: a condition must never produce NaN.
    out = np.zeros(np.broadcast(a, b).shape)
    np.divide(a, b, out=out, where=b != 0)
    return out


def evaluate_condition(expr: Condition, X: np.ndarray) -> np.ndarray:
    """Evaluate an authored condition tree over every row of X (float64, 1.0 = true)."""
    if isinstance(expr, Const):
        return np.full(len(X), float(expr.value))
    if isinstance(expr, FeatureAt):
        return X[:, expr.index].astype(np.float64)
    op, args = expr.op, [evaluate_condition(a, X) for a in expr.args]
    if op == "not":
        return (args[0] == 0).astype(np.float64)
    if op == "neg":
        return -args[0]
    if op == "/":
        return _divide(args[0], args[1])
    return _BINARY[op](args[0], args[1]).astype(np.float64)


class TransitionFunction:
    """One state's transition function: `next_states(X)` gives a label index per row, or -1
    where the agent stays. `labels` are state labels of the behavior; `reads` the feature
    columns of X it reads (None: any), so that the engine computes only those."""

    def __init__(
        self,
        labels: Sequence[str],
        predict: Predict,
        source: str,
        reads: Sequence[int] | None = None,
    ) -> None:
        self.labels = list(labels)
        self.predict = predict
        self.source = source
        self.reads = None if reads is None else tuple(sorted(set(reads)))

    def next_states(self, X: np.ndarray) -> np.ndarray:
        return self.predict(X)


def condition_reads(expr: Condition) -> set[int]:
    """The feature columns an authored condition reads."""
    if isinstance(expr, FeatureAt):
        return {expr.index}
    if isinstance(expr, Const):
        return set()
    return set().union(*(condition_reads(a) for a in expr.args))


def _authored(rules: Sequence[Rule]) -> TransitionFunction:
    labels = [r.to for r in rules]

    def predict(X: np.ndarray) -> np.ndarray:
        out = np.full(len(X), -1, dtype=np.int64)
        for i, rule in enumerate(rules):
            when = rule.when
            hit = np.ones(len(X), bool) if when is None else evaluate_condition(when, X) != 0
            out = np.where((out < 0) & hit, i, out)
        return out

    reads = set().union(*(condition_reads(r.when) for r in rules if r.when is not None))
    return TransitionFunction(labels, predict, "authored", sorted(reads))


def transition_function(slot: Slot, where: str) -> TransitionFunction | None:
    """The function for one slot of a library, or None when the state has no transitions."""
    source = slot.source
    if source == "learn":
        return None
    if source == "authored":
        return _authored(slot.rules) if slot.rules else None
    if source == "trained":
        from hitabc.runtime.learned import features_read, predictor_from_slot

        try:
            predict = predictor_from_slot(slot)
        except (KeyError, TypeError, ValueError, IndexError) as e:
            raise LibraryError(f"{where}: malformed trained transition: {e}") from e
        return TransitionFunction(slot.classes, predict, "trained", features_read(slot))
    raise LibraryError(f"{where}: unknown transition source {source!r}")
