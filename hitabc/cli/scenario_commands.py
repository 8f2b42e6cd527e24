"""`hitabc eval`: scenarios x agent counts x seeds, judged by each scenario's success test with
its hold (the sweep, its runs.csv and summary are hitabc.api.evaluation's)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from hitabc.cli.app import FOLDER, INPUT, cli, command, library_from, primitives_option
from hitabc.cli.types import REPEATS, SEED, SOME_REPEATS, STEPS, area_option
from hitabc.cli.types import agent_counts as _counts
from hitabc.cli.types import int_list as _int_list

if TYPE_CHECKING:
    from hitabc.api.evaluation import Sweep


def _cells(
    ctx: click.Context, param: click.Parameter, value: tuple[str, ...]
) -> list[dict[str, int]]:
    return [_counts(ctx, param, v) for v in value]


def _names(ctx: click.Context, param: click.Parameter, value: str | None) -> list[str]:
    if value is None:
        return []
    names = [n.strip() for n in value.split(",") if n.strip()]
    if not names:
        raise click.BadParameter("name one or more scenarios")
    return names


@cli.command(name="eval")
@click.argument("library", type=INPUT)
@click.option(
    "--scenario",
    "scenarios",
    default=None,
    callback=_names,
    metavar="NAME,...",
    help="Comma-separated scenarios of the library (default: all of them).",
)
@click.option(
    "--formation",
    "formations",
    default=None,
    callback=_names,
    metavar="NAME,...",
    help="The old name of --scenario: a formation (column, row, echelon_left, "
    "echelon_right) names its scenario.",
)
@click.option(
    "--agents",
    "cells",
    multiple=True,
    callback=_cells,
    metavar="GROUP=N,...",
    help="One cell of agent counts over the scenario's (repeat for a grid: "
    "--agents Mid=1 --agents Mid=10). Default: the scenario's counts.",
)
@click.option(
    "--mids",
    default=None,
    callback=lambda c, p, v: None if v is None else _int_list(c, p, v),
    help="Comma-separated Mid counts: one cell each (--agents Mid=N).",
)
@click.option("--seeds", default=20, show_default=True, type=REPEATS, help="Runs per cell.")
@click.option(
    "--first-seed", default=0, show_default=True, type=SEED, help="Seed of the first run."
)
@click.option(
    "--steps",
    default=None,
    type=STEPS,
    help="Step limit of one run (default: the scenario's, 6000 when it names none).",
)
@click.option(
    "--hold",
    type=SOME_REPEATS,
    default=None,
    help="A run succeeds only when its success test has held for this many ticks running; "
    "one that meets it and breaks is a failure (reason 'broke'). Default: the scenario's "
    "hold, 300 ticks when it names none.",
)
@click.option("--jobs", "-j", default=1, show_default=True, type=click.IntRange(1, 1024))
@click.option(
    "--scheduler",
    default=None,
    metavar="ADDRESS",
    help="Send the runs to this dask.distributed scheduler instead of joblib.",
)
@click.option(
    "-o",
    "--output",
    default="out/eval",
    show_default=True,
    type=FOLDER,
    help="Folder for runs.csv, summary.md and a plot per scenario.",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Keep the finished runs of the folder's runs.csv and run only the others.",
)
@click.option("--json", "as_json", is_flag=True, help="Print a JSON summary on stdout.")
@click.option("--quiet", "-q", is_flag=True)
@area_option
@primitives_option
@command
def evaluate(
    library: str,
    scenarios: list[str],
    formations: list[str],
    cells: list[dict[str, int]],
    mids: list[int] | None,
    seeds: int,
    first_seed: int,
    steps: int | None,
    hold: int | None,
    jobs: int,
    scheduler: str | None,
    output: str,
    resume: bool,
    as_json: bool,
    quiet: bool,
    area: float | None,
    primitives: tuple[str, ...],
) -> None:
    """Run scenarios x agent counts x seeds; report the success rate (with the hold), the
    ticks to success and why runs failed."""
    from hitabc.api import evaluation

    lib = library_from(library, primitives)
    names = evaluation.scenario_names(lib, scenarios + formations, library)
    _warn_building_seeds(first_seed, seeds)
    grid: list[dict[str, int]] = list(cells) + [{"Mid": m} for m in (mids or [])]
    plan = evaluation.eval_plan(names, grid, seeds, first_seed, steps, jobs, scheduler, hold, area)
    sweep = evaluation.Sweep(lib, plan)
    out = evaluation.output_folder(output)
    sweep.open(out, resume)
    rows, new = _sweep(sweep, quiet or as_json or bool(scheduler))
    _report(rows, len(rows) - len(new), out, as_json, resume)


def _sweep(sweep: Sweep, quiet: bool) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Every run of the sweep (a progress bar on stderr unless quiet): (all rows, new rows)."""
    if quiet:
        return sweep.run()
    with click.progressbar(length=sweep.remaining, label="evaluating", file=sys.stderr) as bar:
        return sweep.run(bar.update)


def _report(rows: list[dict[str, Any]], kept: int, out: Path, as_json: bool, resume: bool) -> None:
    """summary.md, a plot per scenario, and the table or the JSON summary on stdout."""
    import json

    from hitabc.api.evaluation import write_summary

    summary, table = write_summary(rows, out)
    if as_json:
        click.echo(json.dumps({"runs": len(rows), "resumed": kept, "summary": summary}, indent=1))
    else:
        click.echo(table, nl=False)
        note = f" ({kept} kept from runs.csv)" if resume else ""
        click.echo(f"{len(rows)} runs{note}; results in {out}/")


def _warn_building_seeds(first: int, count: int) -> None:
    """The seed protocol (docs/results.md): results are reported on evaluation seeds."""
    from hitabc.core import seeds

    used = {seeds.seed_range(s) for s in range(first, first + count)}
    if "demonstration" in used:
        click.echo(
            f"warning: seeds {first}-{first + count - 1} include demonstration seeds: runs "
            f"placed like the demonstrations' episodes are no test ({seeds.describe()})",
            err=True,
        )
