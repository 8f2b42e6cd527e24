"""Formation runs judged by their metrics without a scenario, one at a time (`run_job`) or
batched by the engine (`run_jobs`): what tests/test_batch.py compares. `hitabc eval` is
hitabc/formations/evaluate.py, which judges scenarios."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hitabc.formations.metrics import (
    FORMATIONS,
    FormationMetrics,
    Thresholds,
    formation_metrics,
)
from hitabc.library.model import LibraryData
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario


@dataclass(frozen=True)
class EvalJob:
    formation: str
    mids: int
    seed: int
    steps: int
    check_every: int = 10
    #: start area per agent (None: the scenario's default)
    area: float | None = None


DEFAULT_THRESHOLDS = Thresholds()


def run_job(
    library: LibraryData, job: EvalJob, thresholds: Thresholds = DEFAULT_THRESHOLDS
) -> dict[str, Any]:
    """One run from a random placement; success as soon as every metric is within its
    threshold (checked every `check_every` ticks and when the formation reports Done)."""
    import time

    entry, angle = FORMATIONS[job.formation]
    program = RuntimeProgram(library)
    rng = np.random.default_rng(job.seed)
    scenario = build_scenario(program, entry, {"Mid": job.mids}, rng, spacing=job.area)
    engine = Engine(program, scenario)
    world = scenario.world
    head = int(np.flatnonzero(world.group == 0)[0])
    tail = int(np.flatnonzero(world.group == 1)[0])
    goal = next(iter(world.markers.values()))
    t0 = time.perf_counter()
    metrics = formation_metrics(world.pos, world.heading, head, tail, goal, angle)
    success, steps = False, job.steps
    for k in range(1, job.steps + 1):
        engine.step()
        done = engine.top_done()
        if k % job.check_every == 0 or done:
            metrics = formation_metrics(world.pos, world.heading, head, tail, goal, angle)
            if metrics.ok(thresholds):
                success, steps = True, k
                break
            if done:
                steps = k
                break
    return {
        "formation": job.formation,
        "mids": job.mids,
        "seed": job.seed,
        "success": success,
        "steps": steps,
        "done": engine.top_done(),
        **metrics.as_dict(),
        "seconds": round(time.perf_counter() - t0, 3),
    }


def run_jobs(
    library: LibraryData,
    jobs: list[EvalJob],
    thresholds: Thresholds = DEFAULT_THRESHOLDS,
    batch_agents: int | None = None,
) -> list[dict[str, Any]]:
    """The rows of many jobs, batched by runtime.simulate.simulate_many (each run exactly as
    run_job runs it alone); `seconds` is then the batch's wall time until that run ended."""
    from hitabc.runtime.simulate import BATCH_AGENTS, Episode, EpisodeView, simulate_many

    program = RuntimeProgram(library)
    episodes = [
        Episode(FORMATIONS[j.formation][0], {"Mid": j.mids}, j.seed, j.steps, area=j.area)
        for j in jobs
    ]

    def check(view: EpisodeView) -> bool:
        job = jobs[view.index]
        if view.tick % job.check_every and not view.done:
            return False  # a job's own check_every, when the batch's is finer
        view.extra["metrics"] = _metrics(view.pos, view.heading, view.group, view.markers, job)
        return view.extra["metrics"].ok(thresholds)

    every = math.gcd(*(j.check_every for j in jobs)) if jobs else 1
    results = simulate_many(
        program, episodes, check_every=every, stop=check, batch_agents=batch_agents or BATCH_AGENTS
    )
    rows = []
    for job, r in zip(jobs, results, strict=True):
        m = r.extra.get("metrics") or _metrics(
            r.start_pos, r.start_heading, r.group, r.markers, job
        )
        rows.append(
            {
                "formation": job.formation,
                "mids": job.mids,
                "seed": job.seed,
                "success": r.stopped,
                "steps": r.steps,
                "done": r.done,
                **m.as_dict(),
                "seconds": round(r.seconds, 3),
            }
        )
    return rows


def _metrics(
    pos: np.ndarray,
    heading: np.ndarray,
    group: np.ndarray,
    markers: dict[str, tuple[float, float]],
    job: EvalJob,
) -> FormationMetrics:
    head = int(np.flatnonzero(group == 0)[0])
    tail = int(np.flatnonzero(group == 1)[0])
    goal = next(iter(markers.values()))
    return formation_metrics(pos, heading, head, tail, goal, FORMATIONS[job.formation][1])
