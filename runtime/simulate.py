"""One run from start to finish: set up the scenario, tick the engine, record what was asked
for. The CLI, the demonstrators and the evaluator all run through here."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.library.scenario_data import Scenario
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.success import HoldTracker, Judge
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
) -> RunResult:
    """Run `entry` for at most `steps` ticks (fewer when it finishes and until_done)."""
    rng = np.random.default_rng(seed)
    scenario = build_scenario(program, entry, counts, rng, teams=teams, params=params, spacing=area)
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
class Episode:
    """One independent run of simulate_many: its entry behavior, agents per group, seed of
    the placement and most ticks (fewer when it finishes first)."""

    entry: str
    counts: Mapping[str, int]
    seed: int = 0
    steps: int = 2000
    teams: int = 1
    #: start area per agent (None: the scenario's default)
    area: float | None = None


@dataclass
class EpisodeView:
    """An episode as a stop check sees it: its tick, Done flag and world rows (views into
    the batch's arrays: copy what you keep), and a dict kept into its result."""

    index: int
    tick: int
    done: bool
    pos: np.ndarray
    heading: np.ndarray
    group: np.ndarray
    markers: dict[str, tuple[float, float]]
    extra: dict[str, Any]


@dataclass
class EpisodeResult:
    episode: Episode
    #: ticks run: the tick it finished (Done with until_done, or stopped), else its steps
    steps: int
    #: whether the top-level behavior had finished when the episode ended
    done: bool
    #: whether the stop check ended it
    stopped: bool
    start_pos: np.ndarray
    start_heading: np.ndarray
    pos: np.ndarray
    heading: np.ndarray
    group: np.ndarray
    markers: dict[str, tuple[float, float]]
    #: wall time of its batch from the first tick until this episode ended
    seconds: float
    extra: dict[str, Any] = field(default_factory=dict)


#: A batch holds episodes up to about this many agents in all: beyond it the fixed cost of
#: a tick is already small against the work, and episodes that finish early would idle
#: longer in a larger batch (speed only).
BATCH_AGENTS = 2000

StopCheck = Callable[[EpisodeView], bool]


def simulate_many(
    program: RuntimeProgram,
    episodes: Sequence[Episode],
    until_done: bool = True,
    check_every: int = 1,
    stop: StopCheck | None = None,
    params: WorldParams | None = None,
    batch_agents: int = BATCH_AGENTS,
) -> list[EpisodeResult]:
    """Run every episode, in batches stepped by one engine (runtime/batch.py), each exactly
    as simulate() would run it alone. `stop` is asked every `check_every` ticks and at the
    tick an episode reports Done; True ends the episode there. Results in episode order."""
    results: list[EpisodeResult | None] = [None] * len(episodes)
    for batch in plan_batches(program, episodes, batch_agents):
        scenarios = [_scenario(program, episodes[i], params) for i in batch]
        done = _run_batch(
            program, scenarios, [episodes[i] for i in batch], batch, until_done, check_every, stop
        )
        for i, r in zip(batch, done, strict=True):
            results[i] = r
    return [r for r in results if r is not None]


def plan_batches(
    program: RuntimeProgram, episodes: Sequence[Episode], batch_agents: int = BATCH_AGENTS
) -> list[list[int]]:
    """Episode indices in batches: episodes of one entry and team count, in their order,
    up to about batch_agents agents a batch (an episode larger than that runs alone)."""
    from hitabc.runtime.batch import pack_batches

    kinds = [(ep.entry, ep.teams) for ep in episodes]
    return pack_batches(kinds, [_agents_of(ep) for ep in episodes], batch_agents)


def _agents_of(ep: Episode) -> int:
    """A rough count of an episode's agents, for sizing batches only."""
    return ep.teams * (sum(ep.counts.values()) + 2)


def _scenario(program: RuntimeProgram, ep: Episode, params: WorldParams | None) -> Any:
    rng = np.random.default_rng(ep.seed)
    return build_scenario(
        program, ep.entry, dict(ep.counts), rng, teams=ep.teams, params=params, spacing=ep.area
    )


#: A batch drops its finished episodes once they hold at least this share of its agents.
COMPACT_SHARE = 0.5


def _run_batch(
    program: RuntimeProgram,
    scenarios: list[Any],
    episodes: list[Episode],
    numbers: list[int],
    until_done: bool,
    check_every: int,
    stop: StopCheck | None,
) -> list[EpisodeResult]:
    """Run one batch; numbers are its episodes' places in simulate_many's list."""
    from hitabc.runtime.batch import BatchEngine

    batch = BatchEngine.build(program, scenarios)
    runs = [_EpisodeRun(ep, sc, k) for ep, sc, k in zip(episodes, scenarios, numbers, strict=True)]
    ids = np.arange(len(runs))  # the episode of each of the batch's current episodes
    t0 = time.perf_counter()
    for e in np.flatnonzero([ep.steps <= 0 for ep in episodes]):
        runs[e].finish(batch, int(e), 0, bool(batch.done()[e]), False, t0)
    tick = 0
    while True:
        live = np.array([runs[i].result is None for i in ids])
        if not live.any():
            break
        sizes = np.diff(batch.starts)
        if len(ids) > 1 and sizes[~live].sum() >= COMPACT_SHARE * sizes.sum():
            batch, ids = batch.compact(live), ids[live]
        batch.step()
        tick += 1
        _after_tick(batch, runs, ids, tick, until_done, check_every, stop, t0)
    return [r.result for r in runs if r.result is not None]


def _after_tick(
    batch: Any,
    runs: list[_EpisodeRun],
    ids: np.ndarray,
    tick: int,
    until_done: bool,
    check_every: int,
    stop: StopCheck | None,
    t0: float,
) -> None:
    """Ask the stop check of every live episode that is due, and end the finished ones."""
    done = batch.done()
    world = batch.world
    for e, i in enumerate(ids.tolist()):
        run = runs[i]
        if run.result is not None:
            continue
        d = bool(done[e])
        if stop is not None and (d or tick % check_every == 0):
            rows = batch.rows(e)
            view = EpisodeView(
                run.number,
                tick,
                d,
                world.pos[rows],
                world.heading[rows],
                world.group[rows],
                run.markers,
                run.extra,
            )
            if stop(view):
                run.finish(batch, e, tick, d, True, t0)
                continue
        if (d and until_done) or tick >= run.episode.steps:
            run.finish(batch, e, tick, d, False, t0)


class _EpisodeRun:
    """One episode's start, markers, extra dict and (once it ended) result."""

    def __init__(self, episode: Episode, scenario: Any, number: int) -> None:
        self.episode = episode
        self.number = number
        self.start_pos = scenario.world.pos.copy()
        self.start_heading = scenario.world.heading.copy()
        self.markers = dict(scenario.world.markers)
        self.extra: dict[str, Any] = {}
        self.result: EpisodeResult | None = None

    def finish(self, batch: Any, e: int, tick: int, done: bool, stopped: bool, t0: float) -> None:
        rows, world = batch.rows(e), batch.world
        self.result = EpisodeResult(
            self.episode,
            tick,
            done,
            stopped,
            self.start_pos,
            self.start_heading,
            world.pos[rows].copy(),
            world.heading[rows].copy(),
            world.group[rows].copy(),
            self.markers,
            time.perf_counter() - t0,
            self.extra,
        )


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


def scenario_of(program: RuntimeProgram, name: str | None) -> Scenario | None:
    """The scenario `name` of the program's library (None for no name); RunError naming
    the library's scenarios when it has no such one."""
    if name is None:
        return None
    table = program.library.scenario_table()
    if name not in table:
        from hitabc.core.names import did_you_mean

        known = ", ".join(sorted(table)) or "none"
        raise RunError(
            f"the library has no scenario '{name}'"
            + did_you_mean(name, table)
            + f"; its scenarios: {known}"
        )
    return table[name]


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
    from hitabc.runtime.judging import limits

    limit, hold = limits(spec, scenario)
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


def judge_many(
    program: RuntimeProgram,
    episodes: Sequence[EpisodeSpec],
    on_done: Callable[[Outcome], None] | None = None,
    batch_agents: int | None = None,
) -> list[Outcome]:
    """Run every episode and judge it by its scenario's tests with the hold; outcomes in the
    order of `episodes`, each as run_episode gives it alone (but for `seconds`). Episodes of
    one scenario are stepped together in batches of about batch_agents agents
    (runtime/judging.py; 0: one at a time). `hitabc eval` runs all its episodes through
    here (a share per worker). `on_done` sees each outcome as its episode ends."""
    from hitabc.runtime.judging import JUDGE_BATCH_AGENTS, judge_batched

    size = JUDGE_BATCH_AGENTS if batch_agents is None else batch_agents
    return judge_batched(program, episodes, on_done, size)
