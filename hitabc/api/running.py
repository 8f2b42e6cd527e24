"""Running behaviors as `hitabc run` does: the entry a scenario names, the per-tick trace,
the pictures of a run, and the report of where the agents ended (with the formation metrics
of the paper's task), for a plain run and for a scenario's judged episode."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hitabc.api.library import Library
from hitabc.core.errors import UsageError

if TYPE_CHECKING:
    import numpy as np

    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import Instance, RuntimeProgram
    from hitabc.runtime.simulate import EpisodeSpec, RunResult


def scenario_entry(library: Library, scenario: str, behavior: str | None, what: str) -> str:
    """The entry behavior of `scenario` (RunError for a scenario the library lacks); a
    UsageError when `behavior` (given as the option `what`) names another one."""
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import scenario_of

    decl = scenario_of(RuntimeProgram(library.data), scenario)
    assert decl is not None
    if behavior is not None and behavior != decl.entry:
        raise UsageError(
            f"scenario '{scenario}' runs '{decl.entry}', not '{behavior}': "
            f"drop {what} or name that behavior"
        )
    return decl.entry


def runtime_program(library: Library, entry: str) -> RuntimeProgram:
    """The library resolved for running, with `entry` checked (RunError naming the entries
    when it is none of them)."""
    from hitabc.runtime.program import RuntimeProgram

    program = RuntimeProgram(library.data)
    program.entry(entry)
    return program


def episode(
    entry: str,
    agents: dict[str, int],
    seed: int,
    steps: int | None,
    scenario: str | None,
    hold: int | None,
    area: float | None,
    teams: int,
) -> EpisodeSpec:
    """What one judged episode runs (hitabc.runtime.simulate.EpisodeSpec)."""
    from hitabc.runtime.simulate import EpisodeSpec

    return EpisodeSpec(entry, agents, seed, steps, scenario, hold, area, teams)


def simulate(
    program: RuntimeProgram,
    entry: str,
    *,
    agents: dict[str, int],
    steps: int,
    seed: int = 0,
    teams: int = 1,
    until_done: bool = True,
    keep_trajectory: bool = False,
    every: int = 1,
    on_tick: Callable[[Engine], None] | None = None,
    area: float | None = None,
) -> RunResult:
    """One run of `entry` in the paper's world placed from `seed`, for at most `steps` ticks
    (fewer when it is done and `until_done`); `every`: the trajectory's frame interval,
    `area`: start area per agent (hitabc.runtime.simulate.simulate)."""
    from hitabc.runtime.simulate import simulate as run

    return run(
        program,
        entry,
        agents,
        steps,
        seed=seed,
        teams=teams,
        until_done=until_done,
        keep_trajectory=keep_trajectory,
        every=every,
        on_tick=on_tick,
        area=area,
    )


@contextlib.contextmanager
def recording(trace: str | None, every: int) -> Iterator[Callable[[Any], None]]:
    """A per-tick callback that writes the trace (docs/traces.md) to `trace`, every
    `every`th tick and the last; the file is kept only when the run finished."""
    writer = None
    if trace:
        from hitabc.runtime.trace import TraceWriter

        writer = TraceWriter(trace, every)
    last: list[Any] = []

    def on_tick(engine: Any) -> None:
        if not last:
            last.append(engine)
        if writer is not None:
            writer.record(engine)

    ok = False
    try:
        yield on_tick
        ok = True
    finally:
        if writer is not None:
            writer.close(ok, last[0] if last else None)  # the final tick is always kept


def group_names(program: RuntimeProgram, entry: Instance) -> dict[int, str]:
    """Group index -> name of the agents' groups (-1: the entry's own agent type)."""
    if entry.owner_kind == "agent":
        return {-1: entry.owner}
    names: dict[int, str] = {}
    for ctl in program.controllers.values():
        for g in ctl.groups:
            if g.type_kind == "agent":
                names.setdefault(g.index, g.name)
    return names


def _pictures(
    program: RuntimeProgram,
    engine: Engine,
    start: tuple[np.ndarray, np.ndarray],
    trajectory: np.ndarray | None,
    titles: tuple[str, str],
    outputs: tuple[str | None, str | None],
) -> None:
    world = engine.world
    names = group_names(program, engine.scenario.entry)
    (title, subtitle), (plot, gif) = titles, outputs
    if plot:
        from hitabc.runtime.plot import plot_run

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

        obstacles = (world.obstacles, world.boxes)
        animate_run(
            gif, trajectory, world.group, names, world.markers, title=title, obstacles=obstacles
        )


def draw_run(
    program: RuntimeProgram, result: RunResult, title: str, plot: str | None, gif: str | None
) -> None:
    """The PNG of start and end (`plot`) and the animated GIF (`gif`) of a run, when named."""
    subtitle = f"after {result.steps} ticks" + (" (done)" if result.done else "")
    start = (result.start_pos, result.start_heading)
    _pictures(program, result.engine, start, result.trajectory, (title, subtitle), (plot, gif))


def leaf_lines(engine: Engine) -> list[str]:
    """How many agents are in each innermost behavior and state."""
    behaviors, states = engine.leaf_names()
    tally: dict[tuple[str, str], int] = {}
    for b, s in zip(behaviors, states, strict=True):
        tally[(b, s)] = tally.get((b, s), 0) + 1
    return [f"  {n:>6} agents in {b} / {s}" for (b, s), n in sorted(tally.items())]


def run_report(behavior: str, result: RunResult) -> list[str]:
    """What `run` prints: the status line, where the agents are, the formation metrics."""
    from hitabc.formations.metrics import formation_report

    engine = result.engine
    status = "done" if result.done else "not done"
    rate = result.agent_steps_per_s
    head = (
        f"{behavior}: {status} after {result.steps} ticks; {engine.world.n} agents; "
        f"{result.seconds:.2f} s ({rate:,.0f} agent-steps/s)"
        if math.isfinite(rate)
        else f"{behavior}: {status} after {result.steps} ticks"
    )
    return [head, *leaf_lines(engine), *formation_report(behavior, engine)]


def run_summary(behavior: str, result: RunResult) -> dict[str, object]:
    """`run --json`: what the text report says, as one object."""
    behaviors, states = result.engine.leaf_names()
    tally: dict[str, int] = {}
    for b, s in zip(behaviors, states, strict=True):
        tally[f"{b} / {s}"] = tally.get(f"{b} / {s}", 0) + 1
    return {
        "behavior": behavior,
        "done": bool(result.done),
        "steps": int(result.steps),
        "agents": int(result.engine.world.n),
        "seconds": round(float(result.seconds), 3),
        "leaves": dict(sorted(tally.items())),
    }


@dataclass(frozen=True)
class ScenarioRun:
    """A judged episode of `run --scenario`: whether it succeeded, and its report."""

    success: bool
    lines: list[str]


def run_scenario(
    program: RuntimeProgram,
    spec: EpisodeSpec,
    on_tick: Callable[[Any], None],
    plot: str | None,
    gif: str | None,
) -> ScenarioRun:
    """One episode judged as `eval` judges it, its pictures drawn when named."""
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
        title = f"{spec.scenario}: {engine.world.n} agents, seed {spec.seed}"
        subtitle = f"after {outcome.steps} ticks" + (" (success)" if outcome.success else "")
        trajectory = np.stack(frames) if frames else None
        _pictures(program, engine, (start[0], start[1]), trajectory, (title, subtitle), (plot, gif))
    verdict = "success" if outcome.success else "failure"
    first = "never" if outcome.first_met is None else f"at tick {outcome.first_met}"
    head = (
        f"{spec.scenario}: {verdict} after {outcome.steps} ticks; {engine.world.n} agents; "
        f"success test first met {first}; hold {outcome.hold}: {outcome.reason}"
    )
    return ScenarioRun(
        outcome.success, [head, *leaf_lines(engine), *formation_report(spec.entry, engine)]
    )


def parse_counts(text: str) -> dict[str, int]:
    """Agent counts as `--agents` takes them: 'Head=1,Mid=10', or a bare count ('*')."""
    from hitabc.runtime.scenario import parse_counts as parse

    return parse(text)


def formation_names() -> tuple[str, ...]:
    """The paper's four line formations (column, row, echelon_left, echelon_right)."""
    from hitabc.formations.metrics import FORMATIONS

    return tuple(FORMATIONS)
