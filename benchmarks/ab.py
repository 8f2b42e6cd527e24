"""A/B runtime comparison of two commits on this noisy machine: the 10k-agent cases of
benchmarks/runtime.py, run in alternation (A B, then B A, ...) so that both see the same
load, each in a process of its own.

    .venv/bin/python benchmarks/ab.py BASE [NEW] [--repeats 10]   # NEW defaults to HEAD

Each commit's `hitabc`, `runtime` and `grammars` are exported (git archive) into a
temporary package tree put first on PYTHONPATH; the benchmark spec is this checkout's.
Printed per workload: every run's agent-steps/s, the medians, the median of the paired
ratios NEW/A and the ratio of the best runs (the least disturbed by other jobs)."""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RUNTIME = ROOT / "benchmarks" / "runtime.py"


def export(rev: str, into: Path) -> Path:
    """The package tree of commit `rev` under `into`: hitabc with runtime and grammars
    inside it, as the installed package lays them out."""
    into.mkdir(parents=True)
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", rev, "hitabc", "runtime", "grammars"],
        check=True,
        capture_output=True,
    ).stdout
    subprocess.run(["tar", "-x", "-C", str(into)], input=archive, check=True)
    (into / "runtime").rename(into / "hitabc" / "runtime")
    (into / "grammars").rename(into / "hitabc" / "grammars")
    return into


def one_run(tree: Path, entry: str) -> float:
    case = dict(entry=entry, agents=10_000, teams=1, ticks=60, warmup=3, reference=False)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    out = subprocess.run(
        [sys.executable, str(RUNTIME), "--one", json.dumps(case)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
        cwd=tempfile.gettempdir(),
    )
    return json.loads(out.stdout.strip().splitlines()[-1])["agent_steps_per_s"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("base")
    ap.add_argument("new", nargs="?", default="HEAD")
    ap.add_argument("--repeats", type=int, default=10)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"A": export(args.base, Path(tmp) / "a"), "B": export(args.new, Path(tmp) / "b")}
        for entry in ("BenchMove", "BenchSpread"):
            rates: dict[str, list[float]] = {"A": [], "B": []}
            for r in range(args.repeats):
                for side in "AB" if r % 2 == 0 else "BA":
                    rates[side].append(one_run(trees[side], entry))
            paired = statistics.median(b / a for a, b in zip(rates["A"], rates["B"], strict=True))
            print(f"{entry}: A={args.base} " + " ".join(f"{x:,.0f}" for x in rates["A"]))
            print(f"{entry}: B={args.new} " + " ".join(f"{x:,.0f}" for x in rates["B"]))
            print(
                f"{entry}: median A {statistics.median(rates['A']):,.0f}, "
                f"median B {statistics.median(rates['B']):,.0f}, median B/A {paired:.3f}, "
                f"best B/best A {max(rates['B']) / max(rates['A']):.3f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
