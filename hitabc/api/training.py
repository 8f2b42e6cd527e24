"""What the training commands report beyond the trained library: the sample counts, the
states left to learn and the authored transitions training replaced (`hitabc train`), and the
learning curve of `hitabc score --plot`."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from hitabc.api.library import Library, Paths, _paths
from hitabc.core.errors import UsageError

if TYPE_CHECKING:
    from hitabc.learning.curve import CurvePoint


@dataclass(frozen=True)
class TrainingReport:
    """A trained library's training, as `hitabc train` reports it."""

    learner: str
    #: behavior -> state -> samples, in the order training saw them
    samples: Mapping[str, Mapping[str, int]]
    #: behavior -> the states whose authored transitions trained ones replace
    replaced: Mapping[str, list[str]]
    #: behavior -> the states still to be learned (they stay put at run time)
    untrained: Mapping[str, list[str]]

    @property
    def trained_states(self) -> int:
        return sum(len(v) for v in self.samples.values())

    @property
    def idle(self) -> list[str]:
        """Behaviors with states to learn and no samples at all."""
        return [b for b in self.untrained if b not in self.samples]


def training_report(library: Library) -> TrainingReport:
    """The report of a trained library (UsageError for an untrained one)."""
    from hitabc.learning.train import replaced_authored, untrained_states

    training = library.data.training
    if training is None:
        raise UsageError("the library is not trained: it has no training to report")
    return TrainingReport(
        training.learner,
        {b: dict(counts) for b, counts in training.samples.items()},
        replaced_authored(library.data),
        untrained_states(library.data),
    )


def learning_curve(
    library: Library, train_demos: Paths | None, demos: Paths, plot: str | os.PathLike[str]
) -> Sequence[CurvePoint]:
    """Retrain `library` (its learner, options and seed) on growing parts of `train_demos`
    (default: the demonstrations its training record names), score each part on `demos`,
    and draw the curve to `plot` (.png or .svg); the points, smallest part first."""
    from hitabc.core.fileio import check_writable
    from hitabc.learning.curve import learning_curve as curve
    from hitabc.learning.curve import plot_curve, training_sources

    path = os.fspath(plot)
    check_writable(path)
    sources = _paths(train_demos) if train_demos else training_sources(library.data)
    points = curve(library.data, sources, _paths(demos))
    plot_curve(points, path)
    return points
