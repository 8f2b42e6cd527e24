"""Runs from start to finish: set up the world, tick the engine, judge it, record what was
asked for. The CLI, the demonstrators and the evaluator all run through here; evaluation
runs its episodes through `simulate_many`, the one place that may batch them."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.success import DEFAULT_HOLD, HoldTracker, Judge
from hitabc.runtime.world import WorldParams


@dataclass
class RunResult:
    steps: int
    done: bool
    seconds: float
    agents: int
    start_pos: np.ndarray
    start_heading: np.ndarray
    engine: Engine
    #: (ticks recorded, agents, 2) positions, when a trajectory was kept
    trajectory: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def agent_steps_per_s(self) -> float:
        return self.agents * self.steps / self.seconds if self.seconds > 0 else float("inf")


def simulate(
    program: RuntimeProgram,
    entry: str,
    counts: dict[str, int],
    steps: int,
    seed: int = 0,
    teams: int = 1,
    until_done: bool = True,
    keep_trajectory: bool = False,
    every: int = 1,
    on_tick: Callable[[Engine], None] | None = None,
    params: WorldParams | None = None,
    area: float | None = None,
    scenario: dict[str, Any] | None = None,
) -> RunResult:
    """Run `entry` for at most `steps` ticks (fewer when it finishes and until_done), in
    the world `scenario` lays out (None: the paper's)."""
    rng = np.random.default_rng(seed)
    scenario_ = build_scenario(
        program, entry, counts, rng, teams=teams, params=params, spacing=area, scenario=scenario
    )
    return _tick(program, scenario_, steps, until_done, keep_trajectory, every, on_tick)


def _tick(
    program: RuntimeProgram,
    scenario: Any,
    steps: int,
    until_done: bool,
    keep_trajectory: bool,
    every: int,
    on_tick: Callable[[Engine], None] | None,
) -> RunResult:
    engine = Engine(program, scenario)
    world = scenario.world
    start_pos, start_heading = world.pos.copy(), world.heading.copy()
    frames = [world.pos.copy()] if keep_trajectory else []
    t0 = time.perf_counter()
    ran = 0
    done = False
    for k in range(steps):
        engine.step()
        ran = k + 1
        if on_tick is not None:
            on_tick(engine)
        if keep_trajectory and ran % every == 0:
            frames.append(world.pos.copy())
        if until_done and engine.top_done():
            done = True
            break
    seconds = time.perf_counter() - t0
    done = done or engine.top_done()
    trajectory = np.stack(frames) if frames else None
    return RunResult(ran, done, seconds, world.n, start_pos, start_heading, engine, trajectory)


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run and judge: a scenario of the library (or none: the paper's world,
    judged by the entry's Done), agent counts over the scenario's, a seed, a step limit and
    the hold of its success test."""

    entry: str
    counts: dict[str, int] = field(default_factory=dict)
    seed: int = 0
    #: step limit; None: the scenario's (else 6000)
    steps: int | None = None
    scenario: str | None = None
    #: ticks the success test must hold; None: the scenario's hold, else DEFAULT_HOLD
    hold: int | None = None
    area: float | None = None
    teams: int = 1
    #: stop at the first tick the entry is Done, met or not (the pre-scenario behaviour)
    stop_when_done: bool = False


@dataclass
class Outcome:
    """How one episode ended."""

    spec: EpisodeSpec
    success: bool
    #: ticks run
    steps: int
    #: the first tick the success test was met, and the tick its held streak began
    first_met: int | None
    success_tick: int | None
    hold: int
    #: "held" for a success, else why the run failed
    reason: str
    done: bool
    agents: int
    seconds: float
    #: formation metrics at the end, when the success test reads a formation
    metrics: dict[str, Any] = field(default_factory=dict)


DEFAULT_STEPS = 6000


def scenario_of(program: RuntimeProgram, name: str | None) -> dict[str, Any] | None:
    if name is None:
        return None
    table = program.library.get("scenarios", {})
    if name not in table:
        from hitabc.core.names import did_you_mean

        known = ", ".join(sorted(table)) or "none"
        raise RunError(
            f"the library has no scenario '{name}'"
            + did_you_mean(name, table)
            + f"; its scenarios: {known}"
        )
    return dict(table[name])


def run_episode(
    program: RuntimeProgram,
    spec: EpisodeSpec,
    on_tick: Callable[[Engine], None] | None = None,
) -> tuple[Outcome, Engine]:
    """Run one episode until its success test has held for the hold, its failure test is
    met, or the step limit; returns the outcome and the engine as it ended."""
    scenario = scenario_of(program, spec.scenario)
    rng = np.random.default_rng(spec.seed)
    built = build_scenario(
        program,
        spec.entry,
        spec.counts,
        rng,
        teams=spec.teams,
        spacing=spec.area,
        scenario=scenario,
    )
    engine = Engine(program, built)
    judge = Judge(engine, scenario)
    limit = spec.steps or (scenario or {}).get("steps") or DEFAULT_STEPS
    hold = spec.hold
    if hold is None:
        hold = ((scenario or {}).get("success") or {}).get("hold")
    if hold is None:
        hold = DEFAULT_HOLD
    tracker = HoldTracker(hold)
    success, reason = False, ""
    t0 = time.perf_counter()
    for k in range(1, limit + 1):
        engine.step()
        if on_tick is not None:
            on_tick(engine)
        if tracker.update(k, judge.met()):
            success, reason = True, "held"
            break
        if judge.failed():
            reason = f"failure test met at tick {k}"
            break
        if spec.stop_when_done and engine.top_done():
            reason = f"done at tick {k} without meeting the success test"
            break
    else:
        reason = tracker.reason(limit)
    metrics = judge.formation_now()
    outcome = Outcome(
        spec=spec,
        success=success,
        steps=engine.tick,
        first_met=tracker.first_met,
        success_tick=tracker.streak_start if success else None,
        hold=hold,
        reason=reason,
        done=engine.top_done(),
        agents=engine.world.n,
        seconds=round(time.perf_counter() - t0, 3),
        metrics=metrics.as_dict() if metrics is not None else {},
    )
    return outcome, engine


def simulate_many(
    program: RuntimeProgram,
    episodes: Sequence[EpisodeSpec],
    on_done: Callable[[Outcome], None] | None = None,
) -> list[Outcome]:
    """Run every episode and judge it; outcomes in the order of `episodes`. Evaluation runs
    all its episodes through here (a batch per worker), so that stepping many episodes at
    once needs no change above this function. `on_done` sees each outcome as it comes."""
    out: list[Outcome] = []
    for spec in episodes:
        outcome, _ = run_episode(program, spec)
        out.append(outcome)
        if on_done is not None:
            on_done(outcome)
    return out
