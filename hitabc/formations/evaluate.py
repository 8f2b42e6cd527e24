"""Evaluation of scenarios across agent counts and seeds: independent episodes, run through
`judge_many` in batches fanned out with joblib or to a dask.distributed cluster, judged
by each scenario's success test with its hold, summarised as a table, JSON and plots."""

from __future__ import annotations

import functools
import math
import statistics
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

from hitabc.core.errors import RunError
from hitabc.formations.metrics import FORMATIONS
from hitabc.library.model import LibraryData
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.simulate import DEFAULT_STEPS, EpisodeSpec, Outcome, judge_many
from hitabc.runtime.success import DEFAULT_HOLD

#: Formation metrics at the end of a run whose success test reads a formation.
METRIC_COLUMNS = [
    "head_facing_deg",
    "line_deviation",
    "line_angle_deg",
    "spacing_cv",
    "min_gap",
    "max_gap",
    "orientation_deg",
    "tail_at_end",
    "ideal_deviation",
]
RUN_COLUMNS = [
    "scenario",
    "agents",
    "mids",
    "seed",
    "limit",
    "hold",
    "success",
    "steps",
    "first_met",
    "success_tick",
    "reason",
    "done",
    *METRIC_COLUMNS,
    "seconds",
]

Counts = dict[str, int]


def counts_label(counts: Counts) -> str:
    """{'Mid': 5} -> 'Mid=5'; {} -> 'default'."""
    return ",".join(f"{k}={v}" for k, v in sorted(counts.items())) or "default"


def scenario_name(library: LibraryData, name: str) -> str:
    """A scenario of the library by name; a formation's old name (column, echelon_left)
    names its scenario."""
    table = library.scenario_table()
    if name in table:
        return name
    if name in FORMATIONS and FORMATIONS[name][0] in table:
        return FORMATIONS[name][0]
    from hitabc.core.names import did_you_mean

    known = ", ".join(sorted(table)) or "none (recompile the spec with this hitabc)"
    raise RunError(
        f"the library has no scenario '{name}'"
        + did_you_mean(name, table)
        + f"; its scenarios: {known}"
    )


@dataclass(frozen=True)
class EvalJob:
    scenario: str
    entry: str
    counts: Counts
    seed: int
    steps: int | None = None
    hold: int | None = None
    #: start area per agent (None: the scenario's default)
    area: float | None = None

    def episode(self) -> EpisodeSpec:
        return EpisodeSpec(
            self.entry,
            dict(self.counts),
            seed=self.seed,
            steps=self.steps,
            scenario=self.scenario,
            hold=self.hold,
            area=self.area,
        )


@dataclass
class EvalPlan:
    """Scenarios x agent-count cells x seeds. A cell of bare ints is a Mid count."""

    scenarios: list[str]
    cells: Sequence[Counts | int] = field(default_factory=lambda: [{}])
    seeds: int = 20
    first_seed: int = 0
    #: step limit of a run; None: each scenario's own (else 6000)
    steps: int | None = None
    jobs: int = 1
    scheduler: str | None = None
    #: the hold of the success tests; None: each scenario's own (else 300)
    hold: int | None = None
    area: float | None = None

    def cell_counts(self) -> list[Counts]:
        return [{"Mid": c} if isinstance(c, int) else dict(c) for c in self.cells]

    def job_list(self, library: LibraryData) -> list[EvalJob]:
        out = []
        for name in self.scenarios:
            sc = scenario_name(library, name)
            decl = library.scenario_table()[sc]
            # The limit and the hold as they apply, so that runs.csv says what each run had.
            steps = self.steps or decl.steps or DEFAULT_STEPS
            hold = self.hold
            if hold is None:
                hold = decl.hold
            if hold is None:
                hold = DEFAULT_HOLD
            for counts in self.cell_counts():
                for s in range(self.first_seed, self.first_seed + self.seeds):
                    out.append(EvalJob(sc, decl.entry, counts, s, steps, hold, self.area))
        return out


def row_of(job: EvalJob, o: Outcome) -> dict[str, Any]:
    return {
        "scenario": job.scenario,
        "agents": counts_label(job.counts),
        "mids": job.counts.get("Mid", ""),
        "seed": job.seed,
        "limit": job.steps,
        "hold": o.hold,
        "success": o.success,
        "steps": o.steps,
        "first_met": o.first_met if o.first_met is not None else "",
        "success_tick": o.success_tick if o.success_tick is not None else "",
        "reason": o.reason,
        "done": o.done,
        **o.metrics,
        "seconds": o.seconds,
    }


RunKey = tuple[str, str, int, str, str]


def job_key(job: EvalJob) -> RunKey:
    """What identifies a run in runs.csv (for --resume): scenario, agents, seed, limit, hold."""
    return (job.scenario, counts_label(job.counts), job.seed, str(job.steps), str(job.hold))


def row_key(row: dict[str, Any]) -> RunKey:
    return (
        str(row["scenario"]),
        str(row["agents"]),
        int(row["seed"]),
        str(row["limit"]),
        str(row["hold"]),
    )


def run_batch(
    library: LibraryData,
    jobs: list[EvalJob],
    on_row: Callable[[dict[str, Any]], None] | None = None,
) -> list[dict[str, Any]]:
    """One worker's share: its episodes through judge_many (stepped together in batches),
    as rows; `on_row` sees each row as its run ends."""
    program = RuntimeProgram(library)
    specs = [j.episode() for j in jobs]
    job_of = {id(sp): j for sp, j in zip(specs, jobs, strict=True)}

    def done(o: Outcome) -> None:
        if on_row is not None:
            on_row(row_of(job_of[id(o.spec)], o))

    outcomes = judge_many(program, specs, on_done=done)
    return [row_of(j, o) for j, o in zip(jobs, outcomes, strict=True)]


def evaluate(
    library: LibraryData,
    plan: EvalPlan,
    progress: Callable[[int], None] | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    skip: Iterable[RunKey] = (),
) -> list[dict[str, Any]]:
    """The rows of every run of the plan, but those whose key is in `skip` (finished
    before); `on_row` sees each row as its run ends."""
    done = set(skip)
    jobs = [j for j in plan.job_list(library) if job_key(j) not in done]
    if plan.scheduler:
        rows = _on_dask(library, jobs, plan)
        for r in rows:
            if on_row:
                on_row(r)
    else:
        rows = _on_joblib(library, jobs, plan, progress, on_row)
    return sort_rows(rows, plan, library)


def sort_rows(
    rows: list[dict[str, Any]], plan: EvalPlan, library: LibraryData
) -> list[dict[str, Any]]:
    order = [scenario_name(library, s) for s in plan.scenarios]
    cells = [counts_label(c) for c in plan.cell_counts()]

    def key(r: dict[str, Any]) -> tuple[int, int, int]:
        s = order.index(r["scenario"]) if r["scenario"] in order else len(order)
        c = cells.index(r["agents"]) if r["agents"] in cells else len(cells)
        return s, c, int(r["seed"])

    return sorted(rows, key=key)


def _weight(job: EvalJob) -> int:
    return sum(job.counts.values()) + 2


def _batches(jobs: list[EvalJob], workers: int) -> list[list[EvalJob]]:
    """The jobs in the batches the workers step, heaviest first: the runs of one scenario
    and entry together, cut as runtime.batch.pack_batches cuts them (about equal agents, at
    most about JUDGE_BATCH_AGENTS a batch, and smaller when there are too few agents to
    keep every worker busy). A worker steps its batch as one (runtime/judging.py), so no
    run is cut off from its scenario's others into a batch of a few that pays a tick's
    fixed cost for them alone."""
    from hitabc.runtime.batch import pack_batches
    from hitabc.runtime.judging import JUDGE_BATCH_AGENTS

    sizes = [_weight(j) for j in jobs]
    limit = min(JUDGE_BATCH_AGENTS, math.ceil(sum(sizes) / max(1, workers)))
    groups = pack_batches([(j.scenario, j.entry) for j in jobs], sizes, limit)
    return _heaviest_first([[jobs[i] for i in g] for g in groups])


def _heaviest_first(shares: list[list[EvalJob]]) -> list[list[EvalJob]]:
    """The batches ordered by their estimated work, largest first, so that workers taking
    them in turn end at about the same time (longest-processing-time-first). A run's work
    is its agents times its ticks, and larger teams take more ticks to finish their task
    (the paper's 100-Mid lines run 4,000-6,000 ticks, one Mid 500), so a run counts as its
    agents squared; ties keep the plan's order."""
    return sorted(shares, key=lambda share: -sum(_weight(j) ** 2 for j in share))


def _on_joblib(
    library: LibraryData,
    jobs: list[EvalJob],
    plan: EvalPlan,
    progress: Callable[[int], None] | None,
    on_row: Callable[[dict[str, Any]], None] | None,
) -> list[dict[str, Any]]:
    from joblib import Parallel, delayed

    rows: list[dict[str, Any]] = []
    if plan.jobs == 1:

        def one(r: dict[str, Any]) -> None:  # progress and runs.csv follow each run
            rows.append(r)
            if on_row:
                on_row(r)
            if progress:
                progress(1)

        run_batch(library, jobs, one)
        return rows
    batches = _batches(jobs, plan.jobs)
    parallel = Parallel(n_jobs=plan.jobs, return_as="generator_unordered")
    results = parallel(delayed(run_batch)(library, b) for b in batches)
    for batch_rows in results:
        for r in batch_rows:
            rows.append(r)
            if on_row:
                on_row(r)
        if progress:
            progress(len(batch_rows))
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
        batches = _batches(jobs, 2)
        futures = client.map(run_batch, [lib] * len(batches), batches, pure=False)
        return [r for rows in client.gather(futures) for r in rows]
    finally:
        client.close()


def failure_kind(reason: str) -> str:
    if reason == "held":
        return ""
    for word, kind in (
        ("broke", "broke"),
        ("step limit", "held too short"),
        ("never met", "never met"),
        ("failure test", "failure test"),
        ("done at", "done, not met"),
    ):
        if word in reason:
            return kind
    return reason


def _truthy(v: Any) -> bool:
    return v is True or str(v).lower() == "true"


def summarise(rows: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (scenario, agents): runs, the success rate (with the hold), median ticks to the
    start of the held streak, the failures by kind, the worst line deviation (formations)."""
    cells: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        cells.setdefault((str(r["scenario"]), str(r["agents"])), []).append(r)
    out = []
    for (sc, agents), rs in cells.items():
        wins = [r for r in rs if _truthy(r["success"])]
        failures: dict[str, int] = {}
        for r in rs:
            kind = failure_kind(str(r["reason"]))
            if kind:
                failures[kind] = failures.get(kind, 0) + 1
        deviations = [
            float(r["line_deviation"]) for r in rs if r.get("line_deviation") not in (None, "")
        ]
        rate = len(wins) / len(rs)
        out.append(
            {
                "scenario": sc,
                "agents": agents,
                "mids": rs[0].get("mids", ""),
                "runs": len(rs),
                "success": rate,
                "success_rate": rate,
                "hold": rs[0].get("hold"),
                "median_steps": statistics.median(int(r["success_tick"]) for r in wins)
                if wins
                else None,
                "failures": failures,
                "worst_deviation": max(deviations) if deviations else None,
            }
        )
    return out


def markdown_table(summary: list[dict[str, Any]]) -> str:
    lines = [
        "| scenario | agents | runs | success | median steps | failures | worst deviation |",
        "|---|---|---:|---:|---:|---|---:|",
    ]
    for s in summary:
        steps = "-" if s["median_steps"] is None else f"{s['median_steps']:.0f}"
        dev = "-" if s["worst_deviation"] is None else f"{s['worst_deviation']:.2f}"
        fails = ", ".join(f"{n} {k}" for k, n in sorted(s["failures"].items())) or "-"
        lines.append(
            f"| {s['scenario']} | {s['agents']} | {s['runs']} | "
            f"{100 * s['success']:.0f}% | {steps} | {fails} | {dev} |"
        )
    return "\n".join(lines) + "\n"


def plot_summary(summary: list[dict[str, Any]], folder: str) -> list[str]:
    """One PNG per scenario: success rate and median ticks to success per cell."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hitabc.core.fileio import write_with

    paths = []
    for sc in dict.fromkeys(s["scenario"] for s in summary):
        cells = [s for s in summary if s["scenario"] == sc]
        labels = [s["agents"] for s in cells]
        fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9.6, 4.0))
        ax1.bar(labels, [100 * s["success"] for s in cells], color="tab:green")
        ax1.set_ylim(0, 100)
        ax1.set_ylabel(f"success, % (hold {cells[0].get('hold')})")
        steps = [s["median_steps"] if s["median_steps"] is not None else 0 for s in cells]
        ax2.bar(labels, steps, color="tab:blue")
        ax2.set_ylabel("median ticks to success")
        for ax in (ax1, ax2):
            ax.set_xlabel("agents")
            ax.tick_params(axis="x", labelrotation=30)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle(sc)
        fig.tight_layout()
        path = f"{folder}/{sc}.png"
        write_with(path, functools.partial(fig.savefig, dpi=110, format="png"))
        plt.close(fig)
        paths.append(path)
    return paths
