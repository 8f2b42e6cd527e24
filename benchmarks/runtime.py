"""Runtime benchmark: agent-steps per second of controller-driven formations at 1k, 10k and
100k agents, against the per-agent reference executor at 1k in the same run.

    .venv/bin/python benchmarks/runtime.py            # full run (about two minutes)
    .venv/bin/python benchmarks/runtime.py --quick    # 1k and 10k only

Each size runs in its own process so its peak memory (max RSS) is its own; the 10k cases
run five times and the headline takes each workload's median. The last line is
`agent_steps_per_s_10k=<number> ratio_vs_reference_1k=<number>`."""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SPEC = HERE / "specs" / "bench.hitab"
#: Runs of each 10k-agent case (the headline is their median).
REPEATS = 5


def measure(
    entry: str, agents: int, teams: int, ticks: int, warmup: int, reference: bool, seed: int = 0
) -> dict:
    import numpy as np

    from hitabc.compiler import compile_program
    from hitabc.model.check import load_valid
    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.reference import ReferenceEngine
    from hitabc.runtime.scenario import build_scenario

    program = RuntimeProgram(compile_program(load_valid([str(SPEC)]).program))
    per_team = agents // teams
    scenario = build_scenario(
        program,
        entry,
        {"Mid": per_team - 2},
        np.random.default_rng(seed),
        teams=teams,
        spacing=16.0,
    )
    engine = (ReferenceEngine if reference else Engine)(program, scenario)
    for _ in range(warmup):
        engine.step()
    t0 = time.perf_counter()
    for _ in range(ticks):
        engine.step()
    dt = time.perf_counter() - t0
    n = scenario.world.n
    return {
        "entry": entry,
        "agents": n,
        "teams": teams,
        "ticks": ticks,
        "executor": "reference" if reference else "vectorised",
        "seconds": dt,
        "agent_steps_per_s": n * ticks / dt,
        "ticks_per_s": ticks / dt,
        "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def in_subprocess(**kw) -> dict:
    out = subprocess.run(
        [sys.executable, __file__, "--one", json.dumps(kw)],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--one", help=argparse.SUPPRESS)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    if args.one:
        print(json.dumps(measure(**json.loads(args.one))))
        return
    cases = []
    for entry in ("BenchMove", "BenchSpread"):
        cases.append(dict(entry=entry, agents=1000, teams=1, ticks=3, warmup=2, reference=True))
        for agents, ticks in ((1000, 200), (10_000, 60), (100_000, 12)):
            if args.quick and agents > 10_000:
                continue
            # The headline size runs REPEATS times: on this noisy machine one run of a
            # second can be off by a third.
            for _ in range(REPEATS if agents == 10_000 else 1):
                cases.append(
                    dict(
                        entry=entry, agents=agents, teams=1, ticks=ticks, warmup=3, reference=False
                    )
                )
        cases.append(
            dict(entry=entry, agents=10_000, teams=1000, ticks=60, warmup=3, reference=False)
        )
    results = []
    print(
        f"{'workload':12} {'executor':10} {'agents':>7} {'teams':>5} {'agent-steps/s':>14} "
        f"{'ticks/s':>8} {'max RSS MB':>10}"
    )
    for case in cases:
        r = in_subprocess(**case)
        results.append(r)
        print(
            f"{r['entry']:12} {r['executor']:10} {r['agents']:>7} {r['teams']:>5} "
            f"{r['agent_steps_per_s']:>14,.0f} {r['ticks_per_s']:>8.2f} "
            f"{r['max_rss_mb']:>10.0f}",
            flush=True,
        )

    def rate(entry: str, agents: int, executor: str, teams: int = 1) -> float:
        """The median over the repeats of one case (one run for most)."""
        rates = sorted(
            r["agent_steps_per_s"]
            for r in results
            if r["entry"] == entry
            and r["agents"] == agents
            and r["executor"] == executor
            and r["teams"] == teams
        )
        return rates[len(rates) // 2]

    # The headline is the slower workload's median at 10k.
    headline = min(rate(e, 10_000, "vectorised") for e in ("BenchMove", "BenchSpread"))
    ratio = min(
        rate(e, 1000, "vectorised") / rate(e, 1000, "reference")
        for e in ("BenchMove", "BenchSpread")
    )
    print(f"agent_steps_per_s_10k={headline:.0f} ratio_vs_reference_1k={ratio:.0f}")


if __name__ == "__main__":
    main()
