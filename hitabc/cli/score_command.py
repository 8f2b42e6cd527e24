"""`hitabc score`: replay held-out demonstrations through a library, and draw its learning
curve (`--plot`)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import click

from hitabc.cli.app import (
    EXIT_ERRORS,
    INPUT,
    OUTPUT,
    cli,
    command,
    echo_json,
    json_option,
    library_from,
    primitives_option,
)
from hitabc.cli.types import SHARE, demos_option

if TYPE_CHECKING:
    from hitabc.api import Library


@cli.command()
@click.argument("source", type=INPUT)
@demos_option("Held-out demonstration CSVs: a directory of them or one file; repeatable.")
@click.option(
    "--min-accuracy",
    type=SHARE,
    default=None,
    help="Exit 1 when the overall share of reproduced samples is below this.",
)
@click.option(
    "--misses",
    "show_misses",
    is_flag=True,
    help="List every sample whose next state was not reproduced.",
)
@click.option(
    "--plot",
    type=OUTPUT,
    help="Also write a learning curve (.png or .svg): the library retrained on growing "
    "parts of its demonstrations, each scored on --demos.",
)
@click.option(
    "--train-demos",
    multiple=True,
    type=click.Path(),
    help="With --plot: the demonstrations to retrain on (default: the ones the library was "
    "trained on, as its training record names them).",
)
@json_option
@primitives_option
@command
def score(
    source: str,
    demos: tuple[str, ...],
    min_accuracy: float | None,
    show_misses: bool,
    plot: str | None,
    train_demos: tuple[str, ...],
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Replay held-out demonstrations through the transitions of SOURCE (a trained library,
    or any library or spec) and report the share of samples whose next state it reproduces,
    per behavior and state."""
    library = library_from(source, primitives)
    result = library.score(demos)
    if plot:
        _learning_curve(library, train_demos, demos, plot)
    if as_json:
        echo_json(result.as_dict())
    else:
        click.echo(f"{'behavior':24} {'state':16} {'source':8} {'samples':>7} {'reproduced':>10}")
        for s in result.states:
            click.echo(f"{s.behavior:24} {s.state:16} {s.source:8} {s.total:>7} {s.accuracy:>9.0%}")
            if show_misses:
                for m, got in s.misses:
                    click.echo(
                        f"    {m.file}:{m.line}: {m.state} -> {m.next_state} "
                        f"({m.kind.value}), predicted {got}"
                    )
        click.echo(
            f"overall: {result.right} of {result.total} samples reproduced "
            f"({result.accuracy:.1%}); switches to another state: "
            f"{result.switches_right} of {result.switches}"
        )
    if min_accuracy is not None and result.accuracy < min_accuracy:
        click.echo(
            f"error: accuracy {result.accuracy:.1%} is below --min-accuracy {min_accuracy:.1%}",
            err=True,
        )
        click.get_current_context().exit(EXIT_ERRORS)


def _learning_curve(
    library: Library, train_demos: tuple[str, ...], demos: tuple[str, ...], plot: str
) -> None:
    from hitabc.api.training import learning_curve

    points = learning_curve(library, train_demos, demos, plot)
    last = points[-1]
    click.echo(
        f"{plot}: learning curve of {len(points)} points, up to {last.samples} samples "
        f"({last.accuracy:.1%})",
        err=True,
    )
