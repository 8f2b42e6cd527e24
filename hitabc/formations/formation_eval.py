"""The formations evaluated by their metrics without a scenario, batched (kept for the batch
engine's tests and scripts/hold_check.py; `hitabc eval` is hitabc/formations/evaluate.py). Evaluation of formations across Mid counts and seeds: independent runs fanned out with
joblib, or to a dask.distributed cluster, summarised as a table and plots."""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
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

RUN_COLUMNS = [
    "formation",
    "mids",
    "seed",
    "success",
    "steps",
    "done",
    "head_facing_deg",
    "line_deviation",
    "line_angle_deg",
    "spacing_cv",
    "min_gap",
    "max_gap",
    "orientation_deg",
    "tail_at_end",
    "ideal_deviation",
    "seconds",
]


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


@dataclass
class EvalPlan:
    formations: list[str]
    mids: list[int]
    seeds: int = 20
    first_seed: int = 0
    steps: int = 6000
    jobs: int = 1
    scheduler: str | None = None
    thresholds: Thresholds = field(default_factory=Thresholds)
    area: float | None = None

    def job_list(self) -> list[EvalJob]:
        unknown = [f for f in self.formations if f not in FORMATIONS]
        if unknown:
            raise RunError(
                f"unknown formation '{unknown[0]}'; formations are " + ", ".join(FORMATIONS)
            )
        return [
            EvalJob(f, m, s, self.steps, area=self.area)
            for f in self.formations
            for m in self.mids
            for s in range(self.first_seed, self.first_seed + self.seeds)
        ]


def evaluate(
    library: LibraryData, plan: EvalPlan, progress: Callable[[int], None] | None = None
) -> list[dict[str, Any]]:
    jobs = plan.job_list()
    for f in plan.formations:
        entry = FORMATIONS[f][0]
        if entry not in library.entries:
            raise RunError(f"the library has no entry '{entry}' for formation {f}")
    if plan.scheduler:
        rows = _on_dask(library, jobs, plan)
    else:
        rows = _on_joblib(library, jobs, plan, progress)
    return sorted(rows, key=lambda r: (plan.formations.index(r["formation"]), r["mids"], r["seed"]))


def job_chunks(jobs: list[EvalJob], batch_agents: int | None = None) -> list[list[EvalJob]]:
    """The jobs in batches of one formation and area (runtime.simulate.plan_batches, in job
    order), the largest batches first so that workers taking them in turn end together."""
    from hitabc.runtime.simulate import BATCH_AGENTS

    limit = batch_agents or BATCH_AGENTS
    chunks: list[list[EvalJob]] = []
    by_kind: dict[tuple[str, float | None], list[EvalJob]] = {}
    for job in jobs:
        by_kind.setdefault((job.formation, job.area), []).append(job)
    for members in by_kind.values():
        current: list[EvalJob] = []
        for job in members:
            if current and sum(j.mids + 2 for j in current) + job.mids + 2 > limit:
                chunks.append(current)
                current = []
            current.append(job)
        chunks.append(current)
    return sorted(chunks, key=lambda c: -sum(j.mids + 2 for j in c))


def _on_joblib(
    library: LibraryData,
    jobs: list[EvalJob],
    plan: EvalPlan,
    progress: Callable[[int], None] | None,
) -> list[dict[str, Any]]:
    from joblib import Parallel, delayed

    rows: list[dict[str, Any]] = []
    chunks = job_chunks(jobs)
    if plan.jobs == 1:
        for chunk in chunks:
            rows.extend(run_jobs(library, chunk, plan.thresholds))
            if progress:
                progress(len(chunk))
        return rows
    parallel = Parallel(n_jobs=plan.jobs, return_as="generator_unordered")
    for part in parallel(delayed(run_jobs)(library, c, plan.thresholds) for c in chunks):
        rows.extend(part)
        if progress:
            progress(len(part))
    return rows


def _on_dask(library: LibraryData, jobs: list[EvalJob], plan: EvalPlan) -> list[dict[str, Any]]:
    try:
        from dask.distributed import Client
    except ImportError as e:
        raise RunError("--scheduler needs dask.distributed: pip install 'hitabc[dask]'") from e
    try:
        client = Client(plan.scheduler, timeout=10)
    except OSError as e:
        raise RunError(f"cannot reach the dask scheduler at {plan.scheduler}: {e}") from e
    try:
        lib = client.scatter(library, broadcast=True)
        chunks = job_chunks(jobs)
        futures = client.map(
            run_jobs, [lib] * len(chunks), chunks, [plan.thresholds] * len(chunks), pure=False
        )
        return [row for part in client.gather(futures) for row in part]
    finally:
        client.close()


def summarise(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (formation, mids): runs, success rate, median steps of successes, worst
    deviation from the line at the end."""
    cells: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((r["formation"], r["mids"]), []).append(r)
    out = []
    for (f, m), rs in cells.items():
        wins = [r for r in rs if r["success"]]
        out.append(
            {
                "formation": f,
                "mids": m,
                "runs": len(rs),
                "success_rate": len(wins) / len(rs),
                "median_steps": statistics.median(r["steps"] for r in wins) if wins else None,
                "worst_deviation": max(r["line_deviation"] for r in rs),
            }
        )
    return out


def markdown_table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| formation | Mids | runs | success | median steps | worst deviation |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for s in summary:
        steps = "-" if s["median_steps"] is None else f"{s['median_steps']:.0f}"
        lines.append(
            f"| {s['formation']} | {s['mids']} | {s['runs']} | "
            f"{100 * s['success_rate']:.0f}% | {steps} | "
            f"{s['worst_deviation']:.2f} |"
        )
    return "\n".join(lines) + "\n"


def plot_summary(summary: list[dict[str, Any]], path_success: str, path_steps: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hitabc.core.fileio import write_with

    formations = sorted({s["formation"] for s in summary})
    for key, path, label in (
        ("success_rate", path_success, "success rate"),
        ("median_steps", path_steps, "median ticks to form"),
    ):
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for f in formations:
            pts = sorted(
                (s["mids"], s[key]) for s in summary if s["formation"] == f and s[key] is not None
            )
            if pts:
                ax.plot([p[0] for p in pts], [p[1] for p in pts], marker="o", label=f)
        ax.set_xscale("log")
        ax.set_xlabel("Mid agents")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if ax.lines:
            ax.legend()
        else:  # e.g. steps to form when no run formed
            ax.text(0.5, 0.5, "no run formed", ha="center", va="center", transform=ax.transAxes)
        fig.tight_layout()
        write_with(path, functools.partial(fig.savefig, dpi=110, format="png"))
        plt.close(fig)
