"""Training a compiled library from demonstration CSVs: one classifier per (behavior, state)
with samples, written into a copy of the library as plain arrays (docs/learning.md).

This is the one module of `hitabc` outside the CLI that imports `hitabc.runtime`: fitting and
predicting share the learners in `hitabc.learning.learners`, so that the arrays a trained library
holds are read by exactly the code that wrote them. Training is a runtime capability; the
parser and the compiler still never see the runtime."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from types import MappingProxyType

import numpy as np

from hitabc.core.errors import DemoError, Diagnostic, Span, UsageError
from hitabc.core.version import __version__
from hitabc.learning.learners import LEARNERS, LearnOptions, fit_slot, options_for, reads_of
from hitabc.learning.samples import Demonstrations, load_demos
from hitabc.library.model import Behavior, LibraryData, Slot, Training, freeze

#: progress(done, total, "Behavior.State") after each slot is fitted.
Progress = Callable[[int, int, str], None]
#: The largest feature value a learner can use: scikit-learn's trees compare features in
#: single precision, where anything larger is infinite.
MAX_LEARNABLE = float(np.finfo(np.float32).max)


def train_library(
    library: LibraryData,
    demo_paths: Iterable[str | Path],
    learner: str = "tree",
    *,
    max_depth: int | None = None,
    min_samples_leaf: int = 1,
    k: int = 1,
    prune: float | None = None,
    seed: int = 0,
    progress: Progress | None = None,
    skip_unknown: bool = False,
    skipped: list[tuple[str, str]] | None = None,
) -> LibraryData:
    """The trained library: a copy of `library` whose slots with samples hold classifiers
    (a behavior's own `learner tree(prune: CF)` wins over `prune`). Raises DemoError listing
    every problem of every demonstration file. With `skip_unknown` the files of behaviors the
    library lacks are left out, and (file, behavior) of each is added to `skipped`."""
    options = checked_options(learner, max_depth, min_samples_leaf, k, prune)
    demos = load_demos(demo_paths, library, skip_unknown)
    if skipped is not None:
        skipped.extend(demos.skipped)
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
    library: LibraryData,
    demos: Demonstrations,
    learner: str,
    options: LearnOptions,
    seed: int = 0,
    progress: Progress | None = None,
) -> LibraryData:
    """As train_library, from demonstrations already loaded and checked. The library given
    is left as it is: the trained one is a new object."""
    check_learnable(library, demos)
    base = forget_training(library)
    slots: dict[str, dict[str, Slot]] = {}
    todo = [(b, s) for b in sorted(demos.samples) for s in _slot_order(base, b, demos)]
    for done, (behavior, state) in enumerate(todo, start=1):
        b = base.behaviors[behavior]
        slots.setdefault(behavior, {})[state] = _trained_slot(
            b, demos, behavior, state, learner, options, seed
        )
        if progress is not None:
            progress(done, len(todo), f"{behavior}.{state}")
    record = {
        "learner": learner,
        "options": options.for_learner(learner),
        "seed": seed,
        "samples": demos.counts(),
        "sources": list(demos.files),
    }
    return dataclasses.replace(
        _with_slots(base, slots),
        kind="trained",
        hitabc_version=__version__,
        training=Training(freeze(record)),
    )


def _with_slots(library: LibraryData, slots: Mapping[str, Mapping[str, Slot]]) -> LibraryData:
    """The library with some transition slots replaced (behavior -> state -> slot)."""
    behaviors = dict(library.behaviors)
    for name, new in slots.items():
        b = behaviors[name]
        transitions = MappingProxyType({**b.transitions, **new})
        behaviors[name] = dataclasses.replace(b, transitions=transitions)
    return dataclasses.replace(library, behaviors=MappingProxyType(behaviors))


def with_behavior(library: LibraryData, source: LibraryData, behavior: str) -> LibraryData:
    """A new library: `library` with `behavior` as `source` has it (a behavior trained on its
    own, as the studio does, put into a library trained on the rest). A trained `source`
    makes the result trained, its sample counts of the behavior in the training record
    (library's record, or source's when library has none)."""
    behaviors = MappingProxyType({**library.behaviors, behavior: source.behaviors[behavior]})
    out = dataclasses.replace(library, behaviors=behaviors)
    if source.training is None:
        return out
    training = library.training or source.training
    samples = source.training.samples.get(behavior)
    if samples is not None:
        training = training.with_samples(behavior, samples)
    return dataclasses.replace(out, kind="trained", training=training)


def check_learnable(library: LibraryData, demos: Demonstrations) -> None:
    """Raise DemoError for every sample value too large for the learners (E066)."""
    diags = []
    for behavior, samples in demos.samples.items():
        features = library.behaviors[behavior].features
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


def _slot_order(library: LibraryData, behavior: str, demos: Demonstrations) -> list[str]:
    """The states of `behavior` that have samples, in the behavior's own order."""
    have = set(demos.states(behavior))
    return [s for s in library.behaviors[behavior].states if s in have]


def _trained_slot(
    b: Behavior,
    demos: Demonstrations,
    behavior: str,
    state: str,
    learner: str,
    options: LearnOptions,
    seed: int,
) -> Slot:
    X, next_states = demos.for_state(behavior, state)
    own = options_for(b, learner, options)
    fitted = fit_slot(
        X, next_states, b.states, b.feature_types, learner, own, seed, reads_of(b, state)
    )
    slot = Slot.from_json(fitted)
    old = b.transitions.get(state, Slot("learn"))
    if old.source == "authored":  # kept so that retraining can start from the spec again
        slot = dataclasses.replace(slot, replaces=old)
    return slot


def forget_training(library: LibraryData) -> LibraryData:
    """The library as compiled: trained slots go back to what the spec said."""
    slots = {
        name: {
            state: slot.replaces or Slot("learn")
            for state, slot in b.transitions.items()
            if slot.trained
        }
        for name, b in library.behaviors.items()
    }
    return dataclasses.replace(
        _with_slots(library, {n: s for n, s in slots.items() if s}), kind="compiled", training=None
    )


def untrained_states(library: LibraryData) -> dict[str, list[str]]:
    """Per behavior, the states still waiting to be learned (they stay put at run time)."""
    out: dict[str, list[str]] = {}
    for name, b in sorted(library.behaviors.items()):
        waiting = [s for s, slot in b.transitions.items() if slot.source == "learn"]
        if waiting:
            out[name] = [s for s in b.states if s in waiting]
    return out


def replaced_authored(library: LibraryData) -> dict[str, list[str]]:
    """Per behavior, the states whose authored transitions training replaced."""
    out: dict[str, list[str]] = {}
    for name, b in sorted(library.behaviors.items()):
        replaced = [s for s in b.states if s in b.transitions and b.transitions[s].replaces]
        if replaced:
            out[name] = replaced
    return out
