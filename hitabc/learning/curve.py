"""A learning curve: how well a library reproduces held-out demonstrations when trained on
the first part of its demonstrations, for growing parts (`hitabc score --plot FILE`)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from hitabc.core.errors import Diagnostic, Span, UsageError
from hitabc.learning.learners import LearnOptions
from hitabc.learning.samples import Demonstrations, load_demos
from hitabc.learning.score import score_demos
from hitabc.learning.train import forget_training, train_from_demos
from hitabc.library.model import LibraryData

#: The shares of the training samples a curve is drawn at.
SHARES = (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
PLOT_FORMATS = ("png", "svg")


@dataclass(frozen=True)
class CurvePoint:
    samples: int  # training samples used
    accuracy: float  # share of held-out samples reproduced
    switches: float  # share of held-out switches to another state reproduced


def training_sources(library: LibraryData) -> list[str]:
    """The demonstrations a trained library was trained on, as its training record says."""
    sources = library.training.sources if library.training else ()
    if not sources:
        raise UsageError(
            Diagnostic(
                "E071",
                "a learning curve retrains the library, and this one names no demonstrations "
                "it was trained on",
                Span("<command line>", 0, 0),
                hint="give them with --train-demos DIR",
            )
        )
    return [str(s) for s in sources]


def _first_part(demos: Demonstrations, share: float) -> Demonstrations:
    """The first `share` of every behavior's samples, in file and row order."""
    part = Demonstrations(files=list(demos.files))
    for behavior, samples in demos.samples.items():
        part.samples[behavior] = samples[: max(1, math.ceil(len(samples) * share))]
    return part


def learning_curve(
    library: LibraryData,
    train_paths: Iterable[str | Path],
    heldout_paths: Iterable[str | Path],
    shares: Sequence[float] = SHARES,
) -> list[CurvePoint]:
    """Retrain `library` (its learner, options and seed) on growing parts of the training
    demonstrations and score each against the held-out ones."""
    training = library.training
    learner = (training.learner if training else "") or "tree"
    fields = LearnOptions.__dataclass_fields__
    recorded = training.options if training else {}
    options = LearnOptions(**{k: v for k, v in recorded.items() if k in fields})
    seed = (training.seed if training else None) or 0
    base = forget_training(library)
    demos = load_demos(train_paths, base)
    heldout = load_demos(heldout_paths, base)
    points: list[CurvePoint] = []
    for share in shares:
        part = _first_part(demos, share)
        score = score_demos(train_from_demos(base, part, learner, options, seed), heldout)
        used = sum(len(v) for v in part.samples.values())
        switches = score.switches_right / score.switches if score.switches else 1.0
        points.append(CurvePoint(used, score.accuracy, switches))
    return points


def plot_curve(points: Sequence[CurvePoint], path: str, title: str = "") -> None:
    """Accuracy against training samples used; PNG or SVG by the file's suffix."""
    suffix = path.rsplit(".", 1)[-1].lower() if "." in path else ""
    if suffix not in PLOT_FORMATS:
        raise UsageError(
            Diagnostic(
                "E071",
                f"a learning curve is written as {' or '.join(PLOT_FORMATS)}: name the file "
                "with one of those suffixes",
                Span(path, 0, 0),
            )
        )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hitabc.core.fileio import write_with

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    xs = [p.samples for p in points]
    ax.plot(xs, [100 * p.accuracy for p in points], marker="o", label="all samples")
    ax.plot(xs, [100 * p.switches for p in points], marker="s", label="switches", alpha=0.8)
    ax.set_xlabel("training samples used")
    ax.set_ylabel("held-out samples reproduced (%)")
    ax.set_ylim(0, 102)
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    ax.set_title(title or "learning curve")
    fig.tight_layout()
    write_with(path, lambda tmp: fig.savefig(tmp, dpi=110, format=suffix), f".{suffix}")
    plt.close(fig)
