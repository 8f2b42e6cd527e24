"""Training from a large demonstration file: time and peak memory of `hitabc train` over a
CSV of N rows (default 1,000,000) for AlignFront of the column formation, its rows made
from the shipped demonstration with other feature values. Prints rows, seconds, peak MB.

    python benchmarks/train_bench.py [ROWS]
"""

from __future__ import annotations

import random
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SPEC = ROOT / "specs" / "formations" / "column.hitab"
SHIPPED = ROOT / "specs" / "formations" / "demos" / "AlignFront.csv"


def write_rows(path: Path, rows: int, seed: int = 0) -> None:
    """`rows` samples: the shipped rows again and again, with angles drawn anew, so the
    learner has a real split to find (turn toward until the angle is small)."""
    rng = random.Random(seed)
    header, *_ = SHIPPED.read_text().splitlines()
    with path.open("w") as fh:
        fh.write(header + "\n")
        for i in range(rows):
            angle = rng.uniform(-180.0, 180.0)
            state = "TurnToward" if i % 2 else "Start"
            nxt = "Done" if state == "TurnToward" and abs(angle) < 5 else "TurnToward"
            kind = "switch" if state != nxt or state == "Start" else "continuation"
            if kind == "continuation":
                nxt = state
            fh.write(f"AlignFront,{i // 100},{i % 100},0,{state},{nxt},{kind},{angle:.5f}\n")


def main() -> None:
    rows = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    with tempfile.TemporaryDirectory() as tmp:
        csv = Path(tmp) / "AlignFront.csv"
        write_rows(csv, rows)
        start = time.perf_counter()
        out = subprocess.run(
            [sys.executable, "-m", "hitabc.cli", "train", str(SPEC), "--demos", str(csv)]
            + ["-o", str(Path(tmp) / "trained.json")],
            capture_output=True,
            text=True,
        )
        seconds = time.perf_counter() - start
        peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        if out.returncode != 0:
            sys.exit(out.stderr)
        size_mb = csv.stat().st_size / 1e6
        print(f"{rows:,} rows ({size_mb:.0f} MB): {seconds:.1f} s, peak {peak_mb:,.0f} MB")


if __name__ == "__main__":
    main()
