"""Judged episodes in batches: many episodes of one scenario stepped together by one engine
(runtime/batch.py), each judged by its own success and failure tests with its own hold, as
runtime.simulate.run_episode judges one run alone. A batch drops its finished episodes
once they hold half its agents, so the slowest ones do not carry the others."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.library.scenario_data import Scenario as ScenarioDecl
from hitabc.runtime.batch import BatchEngine, check_compatible, pack_batches
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import Scenario, build_scenario
from hitabc.runtime.success import DEFAULT_HOLD, HoldTracker, Judge, SharedFormations

#: A batch holds episodes up to about this many agents in all (speed only: beyond it a
#: tick's fixed cost is small against its work, and finished episodes idle longer).
JUDGE_BATCH_AGENTS = 2000
#: A batch drops its finished episodes once they hold at least this share of its agents.
COMPACT_SHARE = 0.5

OnDone = Callable[[Any], None]


def limits(spec: Any, scenario: ScenarioDecl | None) -> tuple[int, int]:
    """An episode's step limit and hold: its own, else its scenario's, else the defaults."""
    from hitabc.runtime.simulate import DEFAULT_STEPS

    limit = spec.steps or (scenario.steps if scenario is not None else None) or DEFAULT_STEPS
    hold = spec.hold
    if hold is None and scenario is not None:
        hold = scenario.hold
    return int(limit), int(DEFAULT_HOLD if hold is None else hold)


def plan_judged(specs: Sequence[Any], batch_agents: int) -> list[list[int]]:
    """Indices of specs in batches: specs of one scenario, entry and team count, in their
    order, up to about batch_agents agents a batch (a larger episode runs alone)."""
    kinds = [(sp.scenario, sp.entry, sp.teams) for sp in specs]
    sizes = [sp.teams * (sum(sp.counts.values()) + 2) for sp in specs]
    return pack_batches(kinds, sizes, batch_agents)


def judge_batched(
    program: RuntimeProgram,
    specs: Sequence[Any],
    on_done: OnDone | None = None,
    batch_agents: int = JUDGE_BATCH_AGENTS,
) -> list[Any]:
    """Outcomes (runtime.simulate.Outcome) of every spec, in order, each equal to
    run_episode's for it alone but for `seconds` (its batch's time until it ended)."""
    from hitabc.runtime.simulate import scenario_of

    out: list[Any] = [None] * len(specs)
    for batch in plan_judged(specs, batch_agents):
        scenario = scenario_of(program, specs[batch[0]].scenario)
        built = [_built(program, specs[i], scenario) for i in batch]
        groups = [list(range(len(batch)))]
        try:
            check_compatible(built)
        except RunError:
            groups = [[k] for k in range(len(batch))]  # episodes that cannot share a world
        for group in groups:
            picked = [batch[k] for k in group]
            runs = [_Run(specs[i], i, scenario) for i in picked]
            for run, sc in zip(runs, [built[k] for k in group], strict=True):
                run.agents = sc.world.n
            for run in _judge_one_batch(program, [built[k] for k in group], runs, scenario):
                out[run.index] = run.outcome
                if on_done is not None:
                    on_done(run.outcome)
    return out


def _built(program: RuntimeProgram, spec: Any, scenario: ScenarioDecl | None) -> Scenario:
    return build_scenario(
        program,
        spec.entry,
        spec.counts,
        np.random.default_rng(spec.seed),
        teams=spec.teams,
        spacing=spec.area,
        scenario=scenario,
    )


class _Run:
    """One episode of a batch: its spec, judge, hold tracker and (once ended) outcome."""

    def __init__(self, spec: Any, index: int, scenario: ScenarioDecl | None) -> None:
        self.spec = spec
        self.index = index
        self.limit, self.hold = limits(spec, scenario)
        self.tracker = HoldTracker(self.hold)
        self.judge: Judge | None = None
        self.agents = 0
        self.outcome: Any = None

    def check(self, tick: int) -> str | None:
        """After a tick: why the episode ends now, or None to go on."""
        judge = self.judge
        assert judge is not None
        if self.tracker.update(tick, judge.met()):
            return "held"
        if judge.failed():
            return f"failure test met at tick {tick}"
        if self.spec.stop_when_done and judge.top_done():
            return f"done at tick {tick} without meeting the success test"
        if tick >= self.limit:
            return self.tracker.reason(self.limit)
        return None

    def finish(self, tick: int, reason: str, t0: float) -> None:
        from hitabc.runtime.simulate import Outcome

        judge = self.judge
        assert judge is not None
        success = reason == "held"
        metrics = judge.formation_now()
        self.outcome = Outcome(
            spec=self.spec,
            success=success,
            steps=tick,
            first_met=self.tracker.first_met,
            success_tick=self.tracker.streak_start if success else None,
            hold=self.hold,
            reason=reason,
            done=judge.top_done(),
            agents=self.agents,
            seconds=round(time.perf_counter() - t0, 3),
            metrics=metrics.as_dict() if metrics is not None else {},
        )


def _judge_one_batch(
    program: RuntimeProgram,
    scenarios: list[Scenario],
    runs: list[_Run],
    scenario: ScenarioDecl | None,
) -> list[_Run]:
    """Step one batch until every episode has ended; the runs in the order they ended."""
    markers = [dict(sc.world.markers) for sc in scenarios]
    batch = BatchEngine.build(program, scenarios)
    # The judges of the episodes not ended yet share their formation answers, a tick's for
    # all at once (the list is kept in place as episodes end).
    live_judges: list[Judge] = []
    shared = SharedFormations(live_judges)
    for e, run in enumerate(runs):
        judge = Judge(batch.engine, scenario, batch.rows(e), batch.ctl_rows(e), markers[e])
        judge.shared = shared
        run.judge = judge
        live_judges.append(judge)
    ids = np.arange(len(runs))  # the run of each of the batch's current episodes
    ended: list[_Run] = []
    t0 = time.perf_counter()
    tick = 0
    while len(ended) < len(runs):
        live = np.array([runs[i].outcome is None for i in ids])
        sizes = np.diff(batch.starts)
        if len(ids) > 1 and sizes[~live].sum() >= COMPACT_SHARE * sizes.sum():
            batch, ids = batch.compact(live), ids[live]
            for e, i in enumerate(ids.tolist()):
                judge = runs[i].judge
                assert judge is not None
                judge.rebase(batch.engine, int(batch.starts[e]), int(batch.ctl_starts[e]))
        batch.step()
        tick += 1
        for i in ids.tolist():
            run = runs[i]
            if run.outcome is not None:
                continue
            reason = run.check(tick)
            if reason is not None:
                run.finish(tick, reason, t0)
                ended.append(run)
                live_judges[:] = [j for j in live_judges if j is not run.judge]
    return ended
