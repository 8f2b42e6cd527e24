"""The commands of scenarios: `hitabc eval` (scenarios x agent counts x seeds, judged by
each scenario's success test with its hold) and the scenario run of `hitabc run --scenario`."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import click

from hitabc.cli.app import FOLDER, INPUT, cli, command, library_from, primitives_option
from hitabc.cli.run_commands import _group_names, _summary_lines
from hitabc.cli.types import AREA, REPEATS, SEED, SOME_REPEATS, STEPS
from hitabc.cli.types import agent_counts as _counts
from hitabc.cli.types import int_list as _int_list
from hitabc.core.errors import UsageError

if TYPE_CHECKING:
    from hitabc.library.model import LibraryData


def run_scenario(program: Any, spec: Any, on_tick: Any, plot: str | None, gif: str | None) -> bool:
    """One episode of `run --scenario`, judged as eval judges it; prints the verdict and
    returns whether the run succeeded."""
    import numpy as np

    from hitabc.formations.metrics import formation_report
    from hitabc.runtime.simulate import run_episode

    frames: list[np.ndarray] = []
    start: list[np.ndarray] = []

    def watch(engine: Any) -> None:
        if not start:
            start.extend([engine.world.pos.copy(), engine.world.heading.copy()])
        on_tick(engine)
        if (plot or gif) and engine.tick % 5 == 0:
            frames.append(engine.world.pos.copy())

    outcome, engine = run_episode(program, spec, watch)
    if start:
        _draw(program, engine, spec, outcome, start, frames, plot, gif)
    verdict = "success" if outcome.success else "failure"
    first = "never" if outcome.first_met is None else f"at tick {outcome.first_met}"
    click.echo(
        f"{spec.scenario}: {verdict} after {outcome.steps} ticks; {engine.world.n} agents; "
        f"success test first met {first}; hold {outcome.hold}: {outcome.reason}"
    )
    for line in [*_summary_lines(engine), *formation_report(spec.entry, engine)]:
        click.echo(line)
    return outcome.success


def _draw(
    program: Any,
    engine: Any,
    spec: Any,
    outcome: Any,
    start: list[Any],
    frames: list[Any],
    plot: str | None,
    gif: str | None,
) -> None:
    import numpy as np

    world = engine.world
    names = _group_names(program, engine.scenario.entry)
    title = f"{spec.scenario}: {world.n} agents, seed {spec.seed}"
    trajectory = np.stack(frames) if frames else None
    if plot:
        from hitabc.runtime.plot import plot_run

        subtitle = f"after {outcome.steps} ticks" + (" (success)" if outcome.success else "")
        plot_run(
            plot,
            start[0],
            start[1],
            world.pos,
            world.heading,
            world.group,
            names,
            world.markers,
            trajectory,
            title=title,
            subtitle=subtitle,
            obstacles=(world.obstacles, world.boxes),
        )
    if gif and trajectory is not None:
        from hitabc.runtime.plot import animate_run

        animate_run(
            gif,
            trajectory,
            world.group,
            names,
            world.markers,
            title=title,
            obstacles=(world.obstacles, world.boxes),
        )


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
@click.option(
    "--area-per-agent",
    "area",
    type=AREA,
    default=None,
    help="Start area per agent in square world units (default 400: "
    "agents scattered about 20 apart; 16 is a dense start).",
)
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
    from hitabc.formations.evaluate import EvalPlan

    lib = library_from(library, primitives)
    names = scenarios + formations or sorted(lib.scenario_table())
    if not names:
        raise UsageError(
            f"'{library}' has no scenario to evaluate: declare one in the spec "
            "(docs/language.md, Scenarios)"
        )
    from hitabc.cli.run_commands import _warn_building_seeds

    _warn_building_seeds(first_seed, seeds)
    grid: list[dict[str, int]] = list(cells) + [{"Mid": m} for m in (mids or [])]
    plan = EvalPlan(
        names, grid or [{}], seeds, first_seed, steps, jobs, scheduler, hold=hold, area=area
    )
    total = len(plan.job_list(lib))
    out = Path(output)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UsageError(f"cannot create the output folder '{out}': {e.strerror}") from e
    rows, new = _sweep(lib, plan, out, resume, quiet or as_json or bool(scheduler), total)
    _report(rows, len(rows) - len(new), out, as_json, resume)


def _sweep(
    lib: LibraryData, plan: Any, out: Any, resume: bool, quiet: bool, total: int
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """Every run of the plan, those of runs.csv kept with --resume; (all rows, new rows)."""
    from hitabc.formations.evaluate import evaluate as run_eval
    from hitabc.formations.evaluate import job_key, sort_rows

    sink = _RunsFile(out / "runs.csv", resume)
    try:
        if quiet:
            new = run_eval(lib, plan, on_row=sink.add, skip=sink.keys)
        else:
            with click.progressbar(
                length=total - len(sink.keys),
                label="evaluating",
                file=sys.stderr,
            ) as bar:
                new = run_eval(lib, plan, bar.update, on_row=sink.add, skip=sink.keys)
    finally:
        sink.close()
    wanted = {job_key(j) for j in plan.job_list(lib)}
    rows = sort_rows([r for r in sink.kept if sink.key(r) in wanted] + new, plan, lib)
    sink.rewrite(rows)
    return rows, new


def _report(rows: list[dict[str, Any]], kept: int, out: Any, as_json: bool, resume: bool) -> None:
    """summary.md, a plot per scenario, and the table or the JSON summary on stdout."""
    import json

    from hitabc.core.fileio import write_text
    from hitabc.formations.evaluate import markdown_table, plot_summary, summarise

    summary = summarise(rows)
    table = markdown_table(summary)
    write_text(out / "summary.md", table)
    plot_summary(summary, str(out))
    if as_json:
        click.echo(json.dumps({"runs": len(rows), "resumed": kept, "summary": summary}, indent=1))
    else:
        click.echo(table, nl=False)
        note = f" ({kept} kept from runs.csv)" if resume else ""
        click.echo(f"{len(rows)} runs{note}; results in {out}/")


class _RunsFile:
    """runs.csv, written row by row as runs finish (so that --resume can continue an
    interrupted sweep), and rewritten in order at the end."""

    def __init__(self, path: Path, resume: bool) -> None:
        import csv

        from hitabc.formations.evaluate import RUN_COLUMNS, row_key

        self.path = path
        self.key = row_key
        self.kept: list[dict[str, str]] = []
        if resume and path.exists():
            try:
                with path.open(newline="", encoding="utf-8") as fh:
                    reader = csv.DictReader(fh)
                    missing = set(RUN_COLUMNS) - set(reader.fieldnames or [])
                    if missing:
                        raise UsageError(
                            f"cannot resume from '{path}': it lacks the column(s) "
                            + ", ".join(sorted(missing))
                        )
                    for row in reader:
                        try:
                            row_key(row)
                        except (KeyError, ValueError):
                            continue  # a row cut short by the interruption
                        if row.get("seconds"):
                            self.kept.append(row)
            except (OSError, UnicodeDecodeError) as e:
                raise UsageError(f"cannot resume from '{path}': {e}") from e
        self.keys = {row_key(r) for r in self.kept}
        try:
            self._fh = path.open("w", newline="", encoding="utf-8")
        except OSError as e:
            raise UsageError(f"cannot write '{path}': {e.strerror}") from e
        self._w = csv.DictWriter(self._fh, RUN_COLUMNS, extrasaction="ignore", lineterminator="\n")
        self._w.writeheader()
        self._w.writerows(self.kept)
        self._fh.flush()

    def add(self, row: dict[str, Any]) -> None:
        self._w.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()

    def rewrite(self, rows: list[dict[str, Any]]) -> None:
        import csv
        import io

        from hitabc.core.fileio import write_text
        from hitabc.formations.evaluate import RUN_COLUMNS

        buf = io.StringIO()
        w = csv.DictWriter(buf, RUN_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        write_text(self.path, buf.getvalue())
