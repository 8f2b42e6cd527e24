"""The commands that execute behaviors: `hitabc run` (`hitabc demonstrate` is in
demonstrate_command, `hitabc eval` in scenario_commands). What they run and report comes
from the API (hitabc.api.running); here are their options, progress bars and output."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING, Any

import click

from hitabc.cli.app import (
    INPUT,
    OUTPUT,
    cli,
    command,
    echo_json,
    json_option,
    library_from,
    primitives_option,
)
from hitabc.cli.terminal import on_terminal
from hitabc.cli.types import REPEATS, SEED, STEPS, area_option, check_team_size
from hitabc.cli.types import agent_counts as _counts
from hitabc.core.errors import RunError, UsageError
from hitabc.core.fileio import check_writable, is_stdout

if TYPE_CHECKING:
    from hitabc.api import Library


def _scenario_entry(lib: Library, scenario: str | None, behavior: str | None, what: str) -> str:
    """The entry behavior a command runs: `what` (--behavior, --entry), or the --scenario's."""
    if scenario is not None:
        from hitabc.api.running import scenario_entry

        return scenario_entry(lib, scenario, behavior, what)
    if behavior is None:
        raise click.UsageError(f"Missing option '{what}': give the behavior, or a --scenario")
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
    type=REPEATS,
    help="Independent copies of the controller hierarchy.",
)
@click.option(
    "--steps",
    default=None,
    type=STEPS,
    help="Most ticks to run (default 2000; with --scenario: its step limit).",
)
@click.option(
    "--seed", default=0, type=SEED, show_default=True, help="Random seed of the placement."
)
@click.option(
    "--until-done/--no-until-done",
    default=True,
    show_default=True,
    help="Stop as soon as the top-level behavior is Done.",
)
@click.option(
    "--trace",
    type=OUTPUT,
    help="Per-tick trace, CSV (.jsonl: JSON Lines); the format is in docs/traces.md.",
)
@click.option(
    "--trace-every",
    default=1,
    show_default=True,
    type=REPEATS,
    help="Record every Nth tick; the last tick is always recorded.",
)
@click.option("--plot", type=OUTPUT, help="PNG of start and end.")
@click.option("--gif", type=OUTPUT, help="Animated GIF of the run (up to 120 frames).")
@click.option("--quiet", "-q", is_flag=True, help="No progress bar.")
@area_option
@json_option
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
    as_json: bool,
    primitives: tuple[str, ...],
) -> None:
    """Run BEHAVIOR of LIBRARY (a compiled or trained .json, or a .hitab spec), or the entry
    of one of its scenarios (--scenario)."""
    from hitabc.api import running

    check_team_size(agents, teams)
    lib = library_from(library, primitives)
    behavior = _scenario_entry(lib, scenario, behavior, "--behavior")
    # An unknown entry is reported before any output is started.
    program = running.runtime_program(lib, behavior)
    for picture in (plot, gif):
        if picture:
            check_writable(picture)  # before the run, not after it
    if scenario is not None:
        spec = running.episode(behavior, agents, seed, steps, scenario, hold, area, teams)
        _run_scenario(program, spec, (trace, trace_every, quiet), plot, gif)
        return
    steps = steps or 2000
    with _run_watchers(trace, trace_every, steps, quiet) as on_tick:
        result = running.simulate(
            program,
            behavior,
            agents=agents,
            steps=steps,
            seed=seed,
            teams=teams,
            until_done=until_done,
            keep_trajectory=bool(plot or gif),
            every=max(1, steps // 400),
            on_tick=on_tick,
            area=area,
        )
    title = f"{behavior}: {result.engine.world.n} agents, seed {seed}"
    running.draw_run(program, result, title, plot, gif)
    if as_json:
        echo_json(running.run_summary(behavior, result))
        return
    to_err = any(is_stdout(out) for out in (trace, plot, gif))  # stdout holds an output
    for line in running.run_report(behavior, result):
        click.echo(line, err=to_err)


def _run_scenario(
    program: Any,
    spec: Any,
    watch: tuple[str | None, int, bool],
    plot: str | None,
    gif: str | None,
) -> None:
    """One episode of `run --scenario` (watch: the trace, its interval, quiet); exit 1 when
    the scenario's tests judge it a failure."""
    from hitabc.api.running import run_scenario

    trace, trace_every, quiet = watch
    with _run_watchers(trace, trace_every, spec.steps or 2000, quiet) as on_tick:
        judged = run_scenario(program, spec, on_tick, plot, gif)
    for line in judged.lines:
        click.echo(line)
    if not judged.success:
        raise SystemExit(1)


@contextlib.contextmanager
def _run_watchers(
    trace: str | None, trace_every: int, steps: int, quiet: bool
) -> Iterator[Callable[[Any], None]]:
    """The per-tick callback of `run`: the trace writer and the progress bar, both closed when
    the run ends (a trace is kept only when the run finished)."""
    from hitabc.api.running import recording

    with recording(trace, trace_every) as record:
        bar = None
        if not quiet and steps >= 200 and on_terminal():
            bar = click.progressbar(length=steps, label="running", file=sys.stderr)
            bar.__enter__()

        def on_tick(engine: Any) -> None:
            record(engine)
            if bar is not None:
                bar.update(1)

        try:
            yield on_tick
        finally:
            if bar is not None:
                bar.__exit__(None, None, None)


__all__ = ["run", "RunError", "UsageError"]
