"""Training a compiled library from demonstration CSVs: one classifier per (behavior, state)
with samples, written into a copy of the library as plain arrays (docs/learning.md).

This is the one module of `hitabc` outside the CLI that imports `hitabc.runtime`: fitting and
predicting share the learners in `hitabc.learning.learners`, so that the arrays a trained library
holds are read by exactly the code that wrote them. Training is a runtime capability; the
parser and the compiler still never see the runtime."""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from hitabc.core.errors import DemoError, Diagnostic, Span, UsageError
from hitabc.core.version import __version__
from hitabc.learning.learners import LEARNERS, LearnOptions, fit_slot, options_for, reads_of
from hitabc.learning.samples import Demonstrations, load_demos

#: progress(done, total, "Behavior.State") after each slot is fitted.
Progress = Callable[[int, int, str], None]
#: The largest feature value a learner can use: scikit-learn's trees compare features in
#: single precision, where anything larger is infinite.
MAX_LEARNABLE = float(np.finfo(np.float32).max)


def train_library(
    library: Mapping[str, Any],
    demo_paths: Iterable[str | Path],
    learner: str = "tree",
    *,
    max_depth: int | None = None,
    min_samples_leaf: int = 1,
    k: int = 1,
    prune: float | None = None,
    seed: int = 0,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """The trained library: a copy of `library` whose slots with samples hold classifiers
    (a behavior's own `learner tree(prune: CF)` wins over `prune`). Raises DemoError listing
    every problem of every demonstration file."""
    options = checked_options(learner, max_depth, min_samples_leaf, k, prune)
    demos = load_demos(demo_paths, library)
    return train_from_demos(library, demos, learner, options, seed, progress)


def checked_options(
    learner: str, max_depth: int | None, min_samples_leaf: int, k: int, prune: float | None = None
) -> LearnOptions:
    where = Span("<command line>", 0, 0)
    if learner not in LEARNERS:
        raise UsageError(
            Diagnostic(
                "E071", f"unknown learner '{learner}'; choose one of {', '.join(LEARNERS)}", where
            )
        )
    options = LearnOptions(max_depth=max_depth, min_samples_leaf=min_samples_leaf, k=k, prune=prune)
    try:
        options.check()
    except ValueError as e:
        raise UsageError(Diagnostic("E071", str(e), where)) from None
    return options


def train_from_demos(
    library: Mapping[str, Any],
    demos: Demonstrations,
    learner: str,
    options: LearnOptions,
    seed: int = 0,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """As train_library, from demonstrations already loaded and checked."""
    check_learnable(library, demos)
    trained = copy.deepcopy(dict(library))
    forget_training(trained)
    todo = [(b, s) for b in sorted(demos.samples) for s in _slot_order(trained, b, demos)]
    for done, (behavior, state) in enumerate(todo, start=1):
        _train_slot(trained["behaviors"][behavior], demos, behavior, state, learner, options, seed)
        if progress is not None:
            progress(done, len(todo), f"{behavior}.{state}")
    trained["kind"] = "trained"
    trained["hitabc_version"] = __version__
    trained["training"] = {
        "learner": learner,
        "options": options.for_learner(learner),
        "seed": seed,
        "samples": demos.counts(),
        "sources": list(demos.files),
    }
    return trained


def check_learnable(library: Mapping[str, Any], demos: Demonstrations) -> None:
    """Raise DemoError for every sample value too large for the learners (E066)."""
    diags = []
    for behavior, samples in demos.samples.items():
        features = library["behaviors"][behavior]["features"]
        diags += [
            Diagnostic(
                "E066",
                f"{name}: {value!r} is too large to learn from; the "
                f"learners work in single precision (at most {MAX_LEARNABLE:.4g})",
                Span(s.file, s.line, 0),
            )
            for s in samples
            for name, value in zip(features, s.values, strict=True)
            if abs(value) > MAX_LEARNABLE
        ]
    if diags:
        raise DemoError(diags)


def _slot_order(library: Mapping[str, Any], behavior: str, demos: Demonstrations) -> list[str]:
    """The states of `behavior` that have samples, in the behavior's own order."""
    have = set(demos.states(behavior))
    return [s for s in library["behaviors"][behavior]["states"] if s in have]


def _train_slot(
    b: dict[str, Any],
    demos: Demonstrations,
    behavior: str,
    state: str,
    learner: str,
    options: LearnOptions,
    seed: int,
) -> None:
    X, next_states = demos.for_state(behavior, state)
    own = options_for(b, learner, options)
    slot = fit_slot(
        X, next_states, b["states"], b["feature_types"], learner, own, seed, reads_of(b, state)
    )
    old = b["transitions"].get(state, {"source": "learn"})
    if old.get("source") == "authored":
        slot["replaces"] = old  # kept so that retraining can start from the spec again
    b["transitions"][state] = slot


def forget_training(library: dict[str, Any]) -> None:
    """Undo a previous training in place: trained slots go back to what the spec said."""
    for b in library["behaviors"].values():
        for state, slot in b["transitions"].items():
            if slot.get("source") == "trained":
                b["transitions"][state] = slot.get("replaces", {"source": "learn"})
    library.pop("training", None)
    library["kind"] = "compiled"


def untrained_states(library: Mapping[str, Any]) -> dict[str, list[str]]:
    """Per behavior, the states still waiting to be learned (they stay put at run time)."""
    out: dict[str, list[str]] = {}
    for name, b in sorted(library["behaviors"].items()):
        waiting = [s for s, slot in b["transitions"].items() if slot.get("source") == "learn"]
        if waiting:
            out[name] = [s for s in b["states"] if s in waiting]
    return out


def replaced_authored(library: Mapping[str, Any]) -> dict[str, list[str]]:
    """Per behavior, the states whose authored transitions training replaced."""
    out: dict[str, list[str]] = {}
    for name, b in sorted(library["behaviors"].items()):
        replaced = [s for s in b["states"] if "replaces" in b["transitions"].get(s, {})]
        if replaced:
            out[name] = replaced
    return out
