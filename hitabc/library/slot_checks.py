"""The transition slots of a library's behaviors checked for what the runtime and the
renderers read of them: authored rules with well-formed conditions over the behavior's
features, trained slots whose learner's arrays are consistent (docs/library-format.md)."""

from __future__ import annotations

import math
import sys
from typing import Any, TypeGuard

from hitabc.core.vocabulary import BINARY_OPS, LEARNERS, TRANSFORMS, UNARY_OPS

#: Problems reported at most; a check stops collecting after this many.
MAX_REPORTED = 20


def _is_str_list(value: Any) -> TypeGuard[list[str]]:
    return isinstance(value, list) and all(isinstance(v, str) for v in value)


def _is_int(value: Any) -> TypeGuard[int]:
    return type(value) is int


def _is_number(value: Any) -> bool:
    """A finite number that converts to a float (JSON integers have no size limit)."""
    if type(value) is int:
        return abs(value) <= sys.float_info.max
    return type(value) is float and math.isfinite(value)


def _r(value: Any, limit: int = 40) -> str:
    """A value as a message shows it: its repr, cut short."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


class SlotChecks:
    """The checks of one transition slot; the reference check collects their problems."""

    problems: list[str]

    def fail(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    def slot(
        self, where: str, slot: Any, states: list[str], n_features: int, replaced: bool = False
    ) -> None:
        source = slot.get("source") if isinstance(slot, dict) else None
        if source == "learn":
            return
        if source == "authored":
            rules = slot.get("rules")
            if not isinstance(rules, list):
                self.fail(where, "authored rules must be a list")
                return
            for i, rule in enumerate(rules):
                if not isinstance(rule, dict) or rule.get("to") not in states:
                    to = rule.get("to") if isinstance(rule, dict) else None
                    self.fail(where, f"rule {i} goes to {_r(to)}, which is not a state")
                elif rule.get("when") is not None:
                    self.condition(f"{where}, rule {i}", rule["when"], n_features)
            return
        if source == "trained" and not replaced:
            self.trained(where, slot, states, n_features)
            if "replaces" in slot:
                self.slot(
                    f"{where} (the slot training replaced)",
                    slot["replaces"],
                    states,
                    n_features,
                    replaced=True,
                )
            return
        self.fail(where, f"unknown transition source {_r(source)}")

    def condition(self, where: str, expr: Any, n_features: int) -> None:
        stack = [expr]
        while stack:
            e = stack.pop()
            if not isinstance(e, dict):
                self.fail(where, f"a condition node must be an object, not {_r(e)}")
            elif "const" in e:
                if not _is_number(e["const"]):
                    self.fail(where, f"constant {_r(e['const'])} is not a number")
            elif "feature" in e:
                if not (_is_int(e["feature"]) and 0 <= e["feature"] < n_features):
                    self.fail(where, f"condition reads feature {_r(e['feature'])} of {n_features}")
            elif isinstance(e.get("args"), list) and (
                (e.get("op") in UNARY_OPS and len(e["args"]) == 1)
                or (e.get("op") in BINARY_OPS and len(e["args"]) == 2)
            ):
                stack.extend(e["args"])
            else:
                self.fail(where, f"malformed condition operator {_r(e.get('op'))}")
            if len(self.problems) > MAX_REPORTED:
                return

    def trained(self, where: str, slot: dict[str, Any], states: list[str], n_features: int) -> None:
        classes, inputs, learner = slot.get("classes"), slot.get("inputs"), slot.get("learner")
        if not _is_str_list(classes) or not classes or any(c not in states for c in classes):
            self.fail(where, "the classes of a trained slot must be its behavior's states")
            return
        if not isinstance(inputs, list) or not all(
            isinstance(i, dict)
            and _is_int(i.get("feature"))
            and 0 <= i["feature"] < n_features
            and i.get("transform") in TRANSFORMS
            for i in inputs
        ):
            self.fail(
                where,
                f"each input must read one of the {n_features} features with a "
                f"transform ({', '.join(TRANSFORMS)})",
            )
            return
        if not _is_int(slot.get("samples")) or slot["samples"] < 0:
            self.fail(where, "samples must be a count")
        if learner == "tree":
            self.tree(where, slot, len(inputs), len(classes))
        elif learner == "knn":
            self.knn(where, slot, len(inputs), len(classes))
        elif learner not in LEARNERS:
            self.fail(where, f"unknown learner {_r(learner)}")

    def tree(self, where: str, slot: dict[str, Any], n_inputs: int, n_classes: int) -> None:
        left, right = slot.get("children_left"), slot.get("children_right")
        arrays = [left, right, slot.get("feature"), slot.get("node_class")]
        samples = slot.get("node_samples", left)
        if not (
            isinstance(left, list)
            and left
            and all(
                isinstance(a, list) and len(a) == len(left) and all(map(_is_int, a))
                for a in [*arrays, samples]
            )
        ):
            self.fail(
                where,
                "a tree needs children_left, children_right, feature, node_class "
                "(and node_samples) as lists of integers of one length",
            )
            return
        threshold = slot.get("threshold")
        if (
            not isinstance(threshold, list)
            or len(threshold) != len(left)
            or not all(map(_is_number, threshold))
        ):
            self.fail(where, "a tree's thresholds must be one finite number per node")
            return
        n = len(left)
        for i, (lo, hi, f, c) in enumerate(zip(*arrays, strict=True)):
            inner = lo >= 0 or hi >= 0
            if not 0 <= c < n_classes:
                self.fail(where, f"tree node {i} answers class {c} of {n_classes}")
            elif inner and not (i < lo < n and i < hi < n and 0 <= f < n_inputs):
                self.fail(where, f"tree node {i} splits on input {f} into nodes {lo} and {hi}")
            elif not inner and (lo, hi) != (-1, -1):
                self.fail(where, f"tree leaf {i} has children {lo} and {hi}")
            else:
                continue
            return

    def knn(self, where: str, slot: dict[str, Any], n_inputs: int, n_classes: int) -> None:
        labels, points, k = slot.get("labels"), slot.get("points"), slot.get("k")
        if not (
            isinstance(labels, list)
            and labels
            and all(_is_int(v) and 0 <= v < n_classes for v in labels)
        ):
            self.fail(where, "kNN labels must be class indices, at least one")
            return
        if not (
            isinstance(points, list)
            and len(points) == len(labels)
            and all(
                isinstance(p, list) and len(p) == n_inputs and all(map(_is_number, p))
                for p in points
            )
        ):
            self.fail(where, f"kNN points must be one row of {n_inputs} numbers per label")
        for key in ("mean", "scale"):
            v = slot.get(key)
            if not (isinstance(v, list) and len(v) == n_inputs and all(map(_is_number, v))):
                self.fail(where, f"kNN {key} must be {n_inputs} numbers")
            elif key == "scale" and any(s <= 0 for s in v):
                self.fail(where, "kNN scales must be positive")
        if not (_is_int(k) and 1 <= k <= len(labels)):
            self.fail(where, f"k must be an integer from 1 to {len(labels)}, not {_r(k)}")
