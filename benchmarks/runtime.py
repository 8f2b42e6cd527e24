"""Runtime benchmark: ticks per second of small teams (12 and 100 agents), agent-steps per
second at 1k, 10k, 100k and 1M agents, the paper's evaluation table end to end, and honest
baselines measured in the same run: a per-agent Python loop over a scipy k-d tree
(benchmarks/naive.py) and, when the `bench` extra is installed, Mesa's Boids example
(benchmarks/mesa_boids.py).

    .venv/bin/python benchmarks/runtime.py            # everything (about ten minutes quiet)
    .venv/bin/python benchmarks/runtime.py --quick    # no 100k, 1M or evaluation
    .venv/bin/python benchmarks/runtime.py --reference   # also the per-agent oracle at 1k

Each case runs in its own process, so its peak memory (max RSS) is its own; the small-team
and 10k cases run REPEATS times and the headline takes their medians. Every case reports
wall-clock and CPU time (the CPU time moves less when the machine is shared). The last line
is `ticks_per_s_12=N ticks_per_s_100=N agent_steps_per_s_10k=N ticks_per_s_100k=N
eval_paper_s=N ratio_vs_naive_1k=N` (N/A for what --quick skips)."""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
SPEC = HERE / "specs" / "bench.hitab"
#: Runs of each small-team and 10k-agent case (the headline is their median).
REPEATS = 5
#: The paper's table: the shipped formations x these Mid counts x 20 seeds, on 2 workers.
PAPER_MIDS = "1,2,3,5,10,20,50,100"


def measure(
    entry: str,
    agents: int,
    teams: int,
    ticks: int,
    warmup: int,
    reference: bool,
    seed: int = 0,
    episodes: int = 1,
) -> dict[str, Any]:
    """One case; with episodes > 1, that many independent runs (seeds seed, seed + 1, ...)
    stepped as one batch (runtime/batch.py), its rates counted per episode."""
    import numpy as np

    from hitabc.compiler import compile_program
    from hitabc.library.model import LibraryData
    from hitabc.model.check import load_valid
    from hitabc.runtime.batch import BatchEngine
    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.reference import ReferenceEngine
    from hitabc.runtime.scenario import build_scenario

    program = RuntimeProgram(
        LibraryData.from_json(compile_program(load_valid([str(SPEC)]).program))
    )
    per_team = agents // teams
    scenarios = [
        build_scenario(
            program,
            entry,
            {"Mid": per_team - 2},
            np.random.default_rng(seed + e),
            teams=teams,
            spacing=16.0,
        )
        for e in range(episodes)
    ]
    scenario = scenarios[0]
    if episodes > 1:
        engine: Any = BatchEngine.build(program, scenarios)
    else:
        engine = (ReferenceEngine if reference else Engine)(program, scenario)
    for _ in range(warmup):
        engine.step()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        engine.step()
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = scenario.world.n
    return {
        "entry": entry,
        "agents": n,
        "teams": teams,
        "ticks": ticks,
        "executor": "reference" if reference else ("batched" if episodes > 1 else "vectorised"),
        "episodes": episodes,
        "seconds": dt,
        "cpu_seconds": cpu,
        "agent_steps_per_s": episodes * n * ticks / dt,
        "ticks_per_s": episodes * ticks / dt,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "cpu_agent_steps_per_s": episodes * n * ticks / cpu,
        "cpu_ticks_per_s": episodes * ticks / cpu,
    }


def baseline(kind: str, agents: int, ticks: int) -> dict[str, Any]:
    """benchmarks/naive.py or benchmarks/mesa_boids.py at one size, in the same shape."""
    sys.path.insert(0, str(HERE))
    module = __import__("naive" if kind == "naive" else "mesa_boids")
    t0 = time.perf_counter()
    r = module.measure(agents, ticks)
    return {
        "cpu_agent_steps_per_s": r["cpu_agent_steps_per_s"],
        "cpu_ticks_per_s": r["cpu_ticks_per_s"],
        "entry": kind,
        "agents": agents,
        "teams": 1,
        "ticks": ticks,
        "executor": kind,
        "seconds": agents * ticks / r["agent_steps_per_s"],
        "cpu_seconds": agents * ticks / r["cpu_agent_steps_per_s"],
        "agent_steps_per_s": r["agent_steps_per_s"],
        "ticks_per_s": r["ticks_per_s"],
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "wall_total": time.perf_counter() - t0,
    }


def paper_eval() -> dict[str, Any]:
    """The paper's table through the CLI (compile, train from the shipped demonstrations,
    then `hitabc eval ... --seeds 20 -j 2`); only the eval is timed."""
    hitabc = [sys.executable, "-m", "hitabc.cli"]
    spec = ROOT / "specs" / "formations" / "formations.hitab"
    with tempfile.TemporaryDirectory() as tmp:
        lib, trained = Path(tmp) / "f.json", Path(tmp) / "t.json"
        run = dict(check=True, capture_output=True, cwd=ROOT)
        subprocess.run([*hitabc, "compile", str(spec), "-o", str(lib)], **run)  # type: ignore[call-overload]
        demos = ROOT / "specs" / "formations" / "demos"
        subprocess.run(  # type: ignore[call-overload]
            [*hitabc, "train", str(lib), "--demos", str(demos), "-o", str(trained)], **run
        )
        cmd = [*hitabc, "eval", str(trained), "--mids", PAPER_MIDS, "--seeds", "20", "-j", "2"]
        t0 = time.perf_counter()
        before = os.times()
        subprocess.run([*cmd, "-o", str(Path(tmp) / "eval"), "-q"], **run)  # type: ignore[call-overload]
        after = os.times()
        wall = time.perf_counter() - t0
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    return {"seconds": wall, "cpu_seconds": cpu}


def in_subprocess(**kw: Any) -> dict[str, Any]:
    out = subprocess.run(
        [sys.executable, __file__, "--one", json.dumps(kw)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def engine_cases(quick: bool, reference: bool, repeats: int = REPEATS) -> list[dict[str, Any]]:
    """(agents, ticks, repeats) per size for both workloads, small teams first."""
    sizes = [(12, 600, repeats), (100, 300, repeats), (1000, 100, 1), (10_000, 60, repeats)]
    if not quick:
        sizes += [(100_000, 10, 1), (1_000_000, 3, 1)]
    cases: list[dict[str, Any]] = []
    for entry in ("BenchMove", "BenchSpread"):
        if reference:
            cases.append(dict(entry=entry, agents=1000, teams=1, ticks=3, warmup=2, reference=True))
        for agents, ticks, repeats in sizes:
            if agents == 1_000_000 and entry == "BenchMove":
                continue  # one workload is enough at a million
            warmup = 20 if agents <= 100 else (1 if agents >= 1_000_000 else 3)
            case = dict(
                entry=entry, agents=agents, teams=1, ticks=ticks, warmup=warmup, reference=False
            )
            cases += [case] * repeats
        cases.append(
            dict(entry=entry, agents=10_000, teams=1000, ticks=60, warmup=3, reference=False)
        )
        for agents in (12, 100):  # many small runs at once, as eval steps them
            batched = dict(entry=entry, agents=agents, teams=1, ticks=200, warmup=20)
            cases += [dict(batched, reference=False, episodes=20)] * 3
    return cases


def baseline_cases() -> list[dict[str, Any]]:
    cases = [
        dict(baseline="naive", agents=100, ticks=100),
        dict(baseline="naive", agents=1000, ticks=10),
        dict(baseline="naive", agents=10_000, ticks=2),
    ]
    try:
        import mesa  # noqa: F401
    except ImportError:
        print("(Mesa not installed: pip install -e '.[bench]' to compare with it)")
        return cases
    return cases + [
        dict(baseline="mesa", agents=100, ticks=30),
        dict(baseline="mesa", agents=10_000, ticks=1),
    ]


def show(r: dict[str, Any]) -> None:
    print(
        f"{r['entry']:12} {r['executor']:10} {r['agents']:>7} {r['teams']:>5} "
        f"{r['agent_steps_per_s']:>14,.0f} {r['ticks_per_s']:>9.2f} "
        f"{r['seconds'] / max(r['cpu_seconds'], 1e-9):>6.2f} {r['max_rss_mb']:>10.0f}",
        flush=True,
    )


def median_of(results: list[dict[str, Any]], key: str, **match: Any) -> float:
    """The median of `key` over the results matching every field of `match` (nan: none)."""
    vals = [r[key] for r in results if all(r.get(k) == v for k, v in match.items())]
    return statistics.median(vals) if vals else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--reference", action="store_true", help="also the per-agent oracle at 1k")
    ap.add_argument("--repeats", type=int, default=REPEATS, help="runs of the headline cases")
    ap.add_argument(
        "--clock",
        choices=("wall", "cpu"),
        default="wall",
        help="rates from wall-clock time (default) or from the process's CPU time, which moves "
        "less on a shared machine (at 10k+ agents it leaves out the helper thread's overlap)",
    )
    args = ap.parse_args()
    if args.one:
        kw = json.loads(args.one)
        if "baseline" in kw:
            print(json.dumps(baseline(kw["baseline"], kw["agents"], kw["ticks"])))
        else:
            print(json.dumps(measure(**kw)))
        return
    print(
        f"{'workload':12} {'executor':10} {'agents':>7} {'teams':>5} {'agent-steps/s':>14} "
        f"{'ticks/s':>9} {'wall/cpu':>6} {'max RSS MB':>10}"
    )
    results = []
    for case in engine_cases(args.quick, args.reference, args.repeats) + baseline_cases():
        r = in_subprocess(**case)
        results.append(r)
        show(r)
    headline(results, None if args.quick else paper_eval(), args.clock)


def headline(results: list[dict[str, Any]], ev: dict[str, Any] | None, clock: str) -> None:
    cpu = "cpu_" if clock == "cpu" else ""

    def rate(agents: int, key: str = "agent_steps_per_s", entry: str | None = None) -> float:
        """The slower workload's median at this size (one team)."""
        entries = [entry] if entry else ["BenchMove", "BenchSpread"]
        key = key if key == "max_rss_mb" else cpu + key
        return min(
            median_of(results, key, entry=e, agents=agents, teams=1, executor="vectorised")
            for e in entries
        )

    for size in (12, 100):
        per_run = min(
            median_of(results, cpu + "ticks_per_s", entry=e, agents=size, executor="batched")
            for e in ("BenchMove", "BenchSpread")
        )
        print(f"{size} agents, 20 runs batched: {per_run:,.0f} ticks/s per run")
    naive_1k = median_of(results, cpu + "agent_steps_per_s", executor="naive", agents=1000)
    for size in (100, 10_000):
        mesa = median_of(results, cpu + "agent_steps_per_s", executor="mesa", agents=size)
        naive = median_of(results, cpu + "agent_steps_per_s", executor="naive", agents=size)
        against_mesa = "Mesa not run" if mesa != mesa else f"{rate(size) / mesa:.1f}x"
        print(
            f"{size} agents: hitabc / naive {rate(size) / naive:.1f}x, "
            f"hitabc / Mesa boids {against_mesa}"
        )
    if ev is not None:
        print(f"paper eval: {ev['seconds']:.1f} s wall, {ev['cpu_seconds']:.1f} s CPU")
    big = rate(1_000_000, "max_rss_mb", "BenchSpread")
    if big == big:
        print(
            f"1M agents: {rate(1_000_000, 'ticks_per_s', 'BenchSpread'):.2f} ticks/s, "
            f"{big:.0f} MB max RSS"
        )

    def num(x: float, digits: int = 0) -> str:
        return "N/A" if x != x else f"{x:.{digits}f}"

    print(
        f"ticks_per_s_12={num(rate(12, 'ticks_per_s'))} "
        f"ticks_per_s_100={num(rate(100, 'ticks_per_s'))} "
        f"agent_steps_per_s_10k={num(rate(10_000))} "
        f"ticks_per_s_100k={num(rate(100_000, 'ticks_per_s'), 2)} "
        f"eval_paper_s={num(ev['seconds'] if ev else float('nan'), 1)} "
        f"ratio_vs_naive_1k={num(rate(1000) / naive_1k, 1)}"
    )


if __name__ == "__main__":
    main()
