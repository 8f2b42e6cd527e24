"""The commands that execute behaviors: `hitabc run` and `hitabc demonstrate`. They are the
only part of hitabc that imports the runtime."""

from __future__ import annotations

import math

import click

from hitabc.cli.app import FOLDER, INPUT, OUTPUT, cli, command, load_catalog, primitives_option
from hitabc.compiler.pipeline import library_from
from hitabc.core.errors import RunError, UsageError
from hitabc.core.fileio import check_writable


def _positive(ctx: click.Context, param: click.Parameter, value: int) -> int:
    if value is not None and value < 1:
        raise click.BadParameter("must be at least 1")
    return value


def _counts(ctx: click.Context, param: click.Parameter, value: str) -> dict[str, int]:
    from hitabc.runtime.scenario import parse_counts

    try:
        return parse_counts(value)
    except RunError as e:
        raise click.BadParameter(e.diagnostics[0].message) from None


def _group_names(program, entry) -> dict[int, str]:  # noqa: ANN001 - runtime types
    if entry.owner_kind == "agent":
        return {-1: entry.owner}
    names: dict[int, str] = {}
    for ctl in program.controllers.values():
        for g in ctl["groups"]:
            if g["type_kind"] == "agent":
                names.setdefault(g["index"], g["name"])
    return names


def _scenario_entry(lib: dict, scenario: str | None, behavior: str | None, what: str) -> str:  # type: ignore[type-arg]
    """The entry behavior a command runs: --behavior, or the --scenario's entry."""
    if scenario is not None:
        from hitabc.runtime.program import RuntimeProgram
        from hitabc.runtime.simulate import scenario_of

        decl = scenario_of(RuntimeProgram(lib), scenario)
        assert decl is not None
        if behavior is not None and behavior != decl["entry"]:
            raise UsageError(
                f"scenario '{scenario}' runs '{decl['entry']}', not '{behavior}': "
                f"drop {what} or name that behavior"
            )
        return str(decl["entry"])
    if behavior is None:
        raise UsageError(f"give the behavior to run with {what}, or a --scenario")
    return behavior


@cli.command()
@click.argument("library", type=INPUT)
@click.option(
    "--behavior", "-b", default=None, help="Entry behavior to run (see 'tree'); or --scenario."
)
@click.option(
    "--scenario",
    "scenario",
    default=None,
    metavar="NAME",
    help="Run in a scenario of the library: its world, placement, step limit, and success "
    "test with its hold (the run stops when the test has held, or its failure test is met).",
)
@click.option(
    "--hold",
    type=click.IntRange(min=0),
    default=None,
    help="With --scenario: ticks its success test must hold (default: the scenario's, "
    "300 when it names none).",
)
@click.option(
    "--agents",
    "agents",
    default="",
    metavar="GROUP=N,...",
    callback=_counts,
    help="Agents per group, e.g. Head=1,Tail=1,Mid=10 (unnamed groups get 1); "
    "for a behavior of basic agents, just a count.",
)
@click.option(
    "--teams",
    default=1,
    show_default=True,
    callback=_positive,
    help="Independent copies of the controller hierarchy.",
)
@click.option(
    "--steps",
    default=None,
    type=click.IntRange(min=1),
    help="Most ticks to run (default 2000; with --scenario: its step limit).",
)
@click.option("--seed", default=0, show_default=True, help="Random seed of the placement.")
@click.option(
    "--until-done/--no-until-done",
    default=True,
    show_default=True,
    help="Stop as soon as the top-level behavior is Done.",
)
@click.option(
    "--trace",
    type=OUTPUT,
    help="Per-tick trace, CSV (.jsonl: JSON Lines); format in docs/traces.md.",
)
@click.option(
    "--trace-every",
    default=1,
    show_default=True,
    callback=_positive,
    help="Record every Nth tick; the last tick is always recorded.",
)
@click.option("--plot", type=OUTPUT, help="PNG of start and end.")
@click.option("--gif", type=OUTPUT, help="Animated GIF of the run (up to 120 frames).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@click.option(
    "--area-per-agent",
    "area",
    type=click.FloatRange(min=1.0, min_open=False),
    default=None,
    help="Start area per agent in square world units (default 400: "
    "agents scattered about 20 apart; 16 is a dense start).",
)
@primitives_option
@command
def run(
    library: str,
    behavior: str | None,
    scenario: str | None,
    hold: int | None,
    agents: dict[str, int],
    teams: int,
    steps: int | None,
    seed: int,
    until_done: bool,
    trace: str | None,
    trace_every: int,
    plot: str | None,
    gif: str | None,
    quiet: bool,
    area: float | None,
    primitives: tuple[str, ...],
) -> None:
    """Run BEHAVIOR of LIBRARY (a compiled or trained .json, or a .hitab spec), or the
    entry of one of its scenarios."""
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import simulate

    lib = library_from(library, load_catalog(primitives))
    behavior = _scenario_entry(lib, scenario, behavior, "--behavior")
    program = RuntimeProgram(lib)
    program.entry(behavior)  # an unknown entry is reported before any output is started
    if scenario is not None:
        _run_scenario(
            program, scenario, behavior, agents, steps, seed, hold, trace, trace_every, plot,
            gif, quiet, area, teams,
        )
        return
    steps = steps or 2000
    counts = agents
    for picture in (plot, gif):
        if picture:
            check_writable(picture)  # before the run, not after it
    writer = None
    if trace:
        from hitabc.runtime.trace import TraceWriter

        writer = TraceWriter(trace, trace_every)
    bar = None
    if not quiet and steps >= 200:
        bar = click.progressbar(length=steps, label="running", file=click.get_text_stream("stderr"))
        bar.__enter__()

    def on_tick(engine) -> None:  # noqa: ANN001
        if writer is not None:
            writer.record(engine)
        if bar is not None:
            bar.update(1)

    ok = False
    try:
        result = simulate(
            program,
            behavior,
            counts,
            steps,
            seed=seed,
            teams=teams,
            until_done=until_done,
            keep_trajectory=bool(plot or gif),
            every=max(1, steps // 400),
            on_tick=on_tick,
            area=area,
        )
        ok = True
    finally:
        if bar is not None:
            bar.__exit__(None, None, None)
        if writer is not None:
            writer.close(ok, result.engine if ok else None)
    engine = result.engine
    world = engine.world
    names = _group_names(program, engine.scenario.entry)
    title = f"{behavior}: {world.n} agents, seed {seed}"
    if plot:
        from hitabc.runtime.plot import plot_run

        plot_run(
            plot,
            result.start_pos,
            result.start_heading,
            world.pos,
            world.heading,
            world.group,
            names,
            world.markers,
            result.trajectory,
            title=title,
            subtitle=f"after {result.steps} ticks" + (" (done)" if result.done else ""),
        )
    if gif and result.trajectory is not None:
        from hitabc.runtime.plot import animate_run

        animate_run(gif, result.trajectory, world.group, names, world.markers, title=title)
    status = "done" if result.done else "not done"
    rate = result.agent_steps_per_s
    click.echo(
        f"{behavior}: {status} after {result.steps} ticks; {world.n} agents; "
        f"{result.seconds:.2f} s ({rate:,.0f} agent-steps/s)"
        if math.isfinite(rate)
        else f"{behavior}: {status} after {result.steps} ticks"
    )
    for line in _summary_lines(engine):
        click.echo(line)
    for line in _formation_lines(behavior, engine):
        click.echo(line)


def _run_scenario(
    program,  # noqa: ANN001 - runtime types
    scenario: str,
    behavior: str,
    agents: dict[str, int],
    steps: int | None,
    seed: int,
    hold: int | None,
    trace: str | None,
    trace_every: int,
    plot: str | None,
    gif: str | None,
    quiet: bool,
    area: float | None,
    teams: int,
) -> None:
    """`run --scenario`: one episode judged by the scenario's tests, as eval judges it."""
    import numpy as np

    from hitabc.runtime.simulate import EpisodeSpec, run_episode

    for picture in (plot, gif):
        if picture:
            check_writable(picture)
    spec = EpisodeSpec(
        behavior, agents, seed=seed, steps=steps, scenario=scenario, hold=hold, area=area,
        teams=teams,
    )
    writer = None
    if trace:
        from hitabc.runtime.trace import TraceWriter

        writer = TraceWriter(trace, trace_every)
    frames: list[np.ndarray] = []
    start: list[np.ndarray] = []

    def on_tick(engine) -> None:  # noqa: ANN001
        if not start:
            start.extend([engine.world.pos.copy(), engine.world.heading.copy()])
        if writer is not None:
            writer.record(engine)
        if (plot or gif) and engine.tick % 5 == 0:
            frames.append(engine.world.pos.copy())

    ok = False
    try:
        outcome, engine = run_episode(program, spec, on_tick)
        ok = True
    finally:
        if writer is not None:
            writer.close(ok, engine if ok else None)
    world = engine.world
    names = _group_names(program, engine.scenario.entry)
    title = f"{scenario}: {world.n} agents, seed {seed}"
    trajectory = np.stack(frames) if frames else None
    if plot and start:
        from hitabc.runtime.plot import plot_run

        plot_run(
            plot, start[0], start[1], world.pos, world.heading, world.group, names,
            world.markers, trajectory, title=title,
            subtitle=f"after {outcome.steps} ticks" + (" (success)" if outcome.success else ""),
        )
    if gif and trajectory is not None:
        from hitabc.runtime.plot import animate_run

        animate_run(gif, trajectory, world.group, names, world.markers, title=title)
    verdict = "success" if outcome.success else "failure"
    first = "never" if outcome.first_met is None else f"at tick {outcome.first_met}"
    click.echo(
        f"{scenario}: {verdict} after {outcome.steps} ticks; {world.n} agents; "
        f"success test first met {first}; hold {outcome.hold}: {outcome.reason}"
    )
    for line in _summary_lines(engine):
        click.echo(line)
    for line in _formation_lines(behavior, engine):
        click.echo(line)
    if not outcome.success:
        raise SystemExit(1)


def _formation_lines(behavior: str, engine) -> list[str]:  # noqa: ANN001
    """Formation metrics (docs/metrics.md) when the behavior is one of the line formations."""
    import numpy as np

    from hitabc.formations.metrics import FORMATIONS, Thresholds, formation_metrics

    angle = next((a for e, a in FORMATIONS.values() if e == behavior), None)
    w = engine.world
    if angle is None or len(engine.ctl_parent) != 1 or not w.markers:
        return []
    heads, tails = np.flatnonzero(w.group == 0), np.flatnonzero(w.group == 1)
    if len(heads) != 1 or len(tails) != 1:
        return []
    m = formation_metrics(
        w.pos, w.heading, int(heads[0]), int(tails[0]), next(iter(w.markers.values())), angle
    )
    t = Thresholds()
    verdict = "formed" if m.ok(t) else "not formed"
    return [
        f"formation: {verdict}",
        f"  head facing goal   {m.head_facing_deg:7.2f} deg  (<= {t.head_facing_deg})",
        f"  line straightness  {m.line_deviation:7.2f}      (<= {t.line_deviation})",
        f"  line angle error   {m.line_angle_deg:7.2f} deg  (<= {t.line_angle_deg})",
        f"  spacing CV         {m.spacing_cv:7.2f}      (<= {t.spacing_cv})",
        f"  smallest gap       {m.min_gap:7.2f}      (>= {t.min_gap})",
        f"  orientation spread {m.orientation_deg:7.2f} deg  (<= {t.orientation_deg})",
        f"  tail at the end    {'yes' if m.tail_at_end else 'no':>7}",
        f"  off the ideal line {m.ideal_deviation:7.2f}      (reported, not a criterion)",
    ]


@cli.command()
@click.argument("trainer", type=INPUT)
@click.option("--behavior", "-b", required=True, help="The behavior to demonstrate.")
@click.option(
    "--entry",
    "-e",
    default=None,
    help="The entry behavior whose runs the demonstration watches (e.g. Column); or --scenario.",
)
@click.option(
    "--scenario",
    "scenario",
    default=None,
    metavar="NAME",
    help="Demonstrate in a scenario of the trainer: its entry, world and placement "
    "(--agents overrides its counts).",
)
@click.option(
    "--agents",
    default=None,
    metavar="GROUP=N,...",
    callback=lambda c, p, v: None if v is None else _counts(c, p, v),
    help="Agents per group (default Mid=3; with --scenario: its counts).",
)
@click.option(
    "--episodes", default=4, show_default=True, callback=_positive, help="Episodes per round."
)
@click.option(
    "--rounds",
    default=8,
    show_default=True,
    callback=_positive,
    help="Most rounds of demonstrate-then-correct.",
)
@click.option(
    "--training-episodes",
    type=click.IntRange(min=0),
    default=None,
    help="Episodes of the first round, training mode (default: --episodes; 0: "
    "only the --cover episodes).",
)
@click.option(
    "--steps", default=3000, show_default=True, callback=_positive, help="Most ticks per episode."
)
@click.option("--seed", default=0, show_default=True)
@click.option(
    "--corrections",
    default=2,
    show_default=True,
    callback=_positive,
    help="Most corrections per state in one episode of testing mode.",
)
@click.option(
    "--before/--no-before",
    "before",
    default=False,
    show_default=True,
    help="With each switch of training mode, also record the tick before it as a "
    "continuation sample.",
)
@click.option(
    "--cover",
    "cover",
    default=0,
    show_default=True,
    type=click.IntRange(min=0),
    metavar="N",
    help="After the training episodes, up to N more in training mode "
    "that record only switches of rules not shown yet.",
)
@click.option(
    "--grace",
    default=0,
    show_default=True,
    type=click.IntRange(min=0),
    metavar="TICKS",
    help="Testing mode: let pass a disagreement the learner makes good within TICKS ticks.",
)
@click.option(
    "--skip-known",
    is_flag=True,
    help="Training mode: record a sample only where the transitions learned from "
    "the samples so far would not already do the same.",
)
@click.option("-o", "--output", required=True, type=OUTPUT, help="The demonstration CSV to write.")
@primitives_option
@command
def demonstrate(
    trainer: str,
    behavior: str,
    entry: str | None,
    scenario: str | None,
    agents: dict[str, int] | None,
    episodes: int,
    training_episodes: int | None,
    rounds: int,
    steps: int,
    seed: int,
    corrections: int,
    before: bool,
    cover: int,
    grace: int,
    skip_known: bool,
    output: str,
    primitives: tuple[str, ...],
) -> None:
    """Record demonstrations of BEHAVIOR by the scripted TRAINER spec (its rules)."""
    import csv

    if training_episodes == 0 and cover == 0:
        raise click.BadParameter(
            "0 training episodes records nothing without --cover N",
            param_hint="'--training-episodes'",
        )

    from hitabc.core.fileio import atomic_open
    from hitabc.learning.demonstrate import Demonstrator, DemoPlan
    from hitabc.runtime.program import RuntimeProgram

    lib = library_from(trainer, load_catalog(primitives))
    entry = _scenario_entry(lib, scenario, entry, "--entry")
    program = RuntimeProgram(lib)
    decl = None
    if scenario is not None:
        from hitabc.runtime.simulate import scenario_of

        decl = scenario_of(program, scenario)
    if agents is None:
        agents = {} if scenario is not None else {"Mid": 3}
    plan = DemoPlan(
        behavior,
        entry,
        agents,
        scenario=decl,
        episodes=episodes,
        training_episodes=training_episodes,
        rounds=rounds,
        steps=steps,
        seed=seed,
        corrections_per_episode=corrections,
        before_samples=before,
        cover_episodes=cover,
        grace=grace,
        skip_known=skip_known,
    )
    demo = Demonstrator(program, plan)

    def progress(rnd: int, n: int) -> None:
        click.echo(f"  round {rnd}: {n} samples", err=True)

    demo.run(progress)
    header, rows = demo.csv_rows()
    with atomic_open(output, "w") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
    click.echo(f"{behavior}: {len(rows)} samples in {demo.rounds_run} round(s) -> {output}")
    missing = demo.uncovered()
    if missing:
        shown = ", ".join(f"{a} -> {b}" for a, b in missing)
        click.echo(
            f"note: {behavior}: rules never demonstrated in training mode: {shown}", err=True
        )


def _int_list(ctx: click.Context, param: click.Parameter, value: str) -> list[int]:
    try:
        out = [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"'{value}' is not a comma-separated list of numbers") from None
    if not out or any(v < 0 for v in out):
        raise click.BadParameter("give one or more counts, none negative")
    return out


def _cells(ctx: click.Context, param: click.Parameter, value: tuple[str, ...]) -> list[dict[str, int]]:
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
@click.option("--seeds", default=20, show_default=True, callback=_positive, help="Runs per cell.")
@click.option("--first-seed", default=0, show_default=True, help="Seed of the first run.")
@click.option(
    "--steps",
    default=None,
    type=click.IntRange(min=1),
    help="Step limit of one run (default: the scenario's, 6000 when it names none).",
)
@click.option(
    "--hold",
    type=click.IntRange(min=0),
    default=None,
    help="A run succeeds only when its success test has held for this many ticks running; "
    "one that meets it and breaks is a failure (reason 'broke'). Default: the scenario's "
    "hold, 300 ticks when it names none.",
)
@click.option("--jobs", "-j", default=1, show_default=True, callback=_positive)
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
    type=click.FloatRange(min=1.0, min_open=False),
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
    import json
    from pathlib import Path

    from hitabc.core.fileio import write_text
    from hitabc.formations.evaluate import (
        EvalPlan,
        markdown_table,
        plot_summary,
        summarise,
    )
    from hitabc.formations.evaluate import evaluate as run_eval

    lib = library_from(library, load_catalog(primitives))
    names = scenarios + formations or sorted(lib.get("scenarios", {}))
    if not names:
        raise UsageError(
            f"'{library}' has no scenario to evaluate: declare one in the spec "
            "(docs/language.md, Scenarios)"
        )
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
    sink = _RunsFile(out / "runs.csv", resume)
    try:
        if quiet or as_json or scheduler:
            new = run_eval(lib, plan, on_row=sink.add, skip=sink.keys)
        else:
            with click.progressbar(
                length=total - len(sink.keys),
                label="evaluating",
                file=click.get_text_stream("stderr"),
            ) as bar:
                new = run_eval(lib, plan, bar.update, on_row=sink.add, skip=sink.keys)
    finally:
        sink.close()
    from hitabc.formations.evaluate import job_key, sort_rows

    wanted = {job_key(j) for j in plan.job_list(lib)}
    rows = sort_rows([r for r in sink.kept if sink.key(r) in wanted] + new, plan, lib)
    sink.rewrite(rows)
    summary = summarise(rows)
    table = markdown_table(summary)
    write_text(out / "summary.md", table)
    plot_summary(summary, str(out))
    if as_json:
        click.echo(
            json.dumps(
                {"runs": len(rows), "resumed": len(rows) - len(new), "summary": summary},
                indent=1,
            )
        )
    else:
        click.echo(table, nl=False)
        kept = f" ({len(rows) - len(new)} kept from runs.csv)" if resume else ""
        click.echo(f"{len(rows)} runs{kept}; results in {out}/")


class _RunsFile:
    """runs.csv, written row by row as runs finish (so that --resume can continue an
    interrupted sweep), and rewritten in order at the end."""

    def __init__(self, path, resume: bool) -> None:  # noqa: ANN001 - a Path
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

    def add(self, row: dict) -> None:  # type: ignore[type-arg]
        self._w.writerow(row)
        self._fh.flush()

    def close(self) -> None:
        self._fh.close()

    def rewrite(self, rows: list) -> None:  # type: ignore[type-arg]
        import csv
        import io

        from hitabc.core.fileio import write_text
        from hitabc.formations.evaluate import RUN_COLUMNS

        buf = io.StringIO()
        w = csv.DictWriter(buf, RUN_COLUMNS, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        w.writerows(rows)
        write_text(self.path, buf.getvalue())


def _summary_lines(engine) -> list[str]:  # noqa: ANN001
    behaviors, states = engine.leaf_names()
    tally: dict[tuple[str, str], int] = {}
    for b, s in zip(behaviors, states, strict=True):
        tally[(b, s)] = tally.get((b, s), 0) + 1
    return [f"  {n:>6} agents in {b} / {s}" for (b, s), n in sorted(tally.items())]


__all__ = ["run", "RunError", "UsageError"]
