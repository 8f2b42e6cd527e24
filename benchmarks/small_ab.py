"""Small-team ticks per second of two checkouts in one run, interleaved (A/B): the code of
this checkout and that of another (`--base DIR`, e.g. a git worktree of an older commit).

    .venv/bin/python benchmarks/small_ab.py --base /tmp/base --mids 3,10,98 --repeat 5
    .venv/bin/python benchmarks/small_ab.py --base /tmp/base --bench BenchMove,BenchSpread

`--bench` times the runtime benchmark's workloads instead (benchmarks/specs/bench.hitab,
built as benchmarks/runtime.py builds them: `--mids` Mids, spacing 16, seed 0), the spec
compiled by each checkout's own compiler.

Each measurement runs in its own process (the checkout's `hitabc` first on the path) and
times `--ticks` ticks of the column formation of the shipped formations library after a
warm-up, as wall time and as the process's CPU time: on a shared machine the CPU time moves
less with the load. The medians of the repeats are printed, and their ratio new / base;
then the "best" rates, from the least CPU time each block of BLOCK ticks took over the
repeats (other work on the machine only ever adds time), and a warning when the runs do
not all end with the same positions and headings."""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent

ONE = r"""
import sys, json, time, hashlib
root, lib, mids, ticks = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()
                    and "editable" not in type(f).__name__.lower()]
sys.path.insert(0, root)
import numpy as np
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
import hitabc.runtime.engine as where
assert where.__file__.startswith(root), where.__file__
entry = sys.argv[5]
if entry == "Column":
    doc = json.load(open(lib))
    try:  # a typed library where the checkout has one
        from hitabc.library.model import LibraryData
        doc = LibraryData.from_json(doc)
    except ImportError:
        pass
    program = RuntimeProgram(doc)
    scenario = build_scenario(program, "Column", {"Mid": mids}, np.random.default_rng(1))
else:
    from hitabc.compiler import compile_program
    from hitabc.library.model import LibraryData
    from hitabc.model.check import load_valid
    doc = compile_program(load_valid([lib]).program)
    program = RuntimeProgram(LibraryData.from_json(doc))
    rng = np.random.default_rng(0)
    scenario = build_scenario(program, entry, {"Mid": mids}, rng, spacing=16.0)
engine = Engine(program, scenario)
for _ in range(20):
    engine.step()
blocks = []
w0, c0 = time.perf_counter(), time.process_time()
for b in range(0, ticks, BLOCK):
    b0 = time.process_time()
    for _ in range(min(BLOCK, ticks - b)):
        engine.step()
    blocks.append(time.process_time() - b0)
w, c = time.perf_counter() - w0, time.process_time() - c0
end = hashlib.sha256(engine.world.pos.tobytes() + engine.world.heading.tobytes()).hexdigest()
print(json.dumps({"agents": scenario.world.n, "wall": ticks / w, "cpu": ticks / c,
                  "blocks": blocks, "end": end}))
"""

#: Ticks per block: each block's CPU time is kept, and the least over the repeats of each
#: block (the run least disturbed by other work) is summed for the "best" rate.
BLOCK = 25


def measure(root: Path, lib: Path, mids: int, ticks: int, entry: str = "Column") -> dict:
    args = [str(root), str(lib), str(mids), str(ticks), entry]
    out = subprocess.run(
        [sys.executable, "-c", f"BLOCK = {BLOCK}\n" + ONE, *args],
        capture_output=True,
        text=True,
        check=True,
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--base", type=Path, required=True)
    ap.add_argument("--library", type=Path, default=ROOT / "out" / "trained.json")
    ap.add_argument("--mids", default="3,10,98")
    ap.add_argument("--ticks", type=int, default=300)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--bench", default="", help="workloads of benchmarks/specs/bench.hitab")
    args = ap.parse_args()
    cases = [("Column", args.library)]
    if args.bench:
        cases = [(e, HERE / "specs" / "bench.hitab") for e in args.bench.split(",")]
    print(
        f"{'agents':>6} {'base ticks/s':>13} {'new ticks/s':>12} {'ratio':>6}  (median wall; cpu)"
    )
    for (entry, lib), mids in ((c, int(m)) for c in cases for m in args.mids.split(",")):
        runs: dict[str, list[dict]] = {"base": [], "new": []}
        for _ in range(args.repeat):
            runs["base"].append(measure(args.base, lib, mids, args.ticks, entry))
            runs["new"].append(measure(ROOT, lib, mids, args.ticks, entry))
        med = {
            k: {m: statistics.median(r[m] for r in v) for m in ("wall", "cpu")}
            for k, v in runs.items()
        }
        best = {
            k: args.ticks / sum(map(min, zip(*(r["blocks"] for r in v), strict=True)))
            for k, v in runs.items()
        }
        same = len({r["end"] for v in runs.values() for r in v}) == 1
        n = runs["new"][0]["agents"]
        print(
            f"{entry} {n:>6} {med['base']['wall']:>13.0f} {med['new']['wall']:>12.0f} "
            f"{med['new']['wall'] / med['base']['wall']:>6.2f}  cpu: {med['base']['cpu']:.4g} -> "
            f"{med['new']['cpu']:.4g} ({med['new']['cpu'] / med['base']['cpu']:.2f}x)  best cpu: "
            f"{best['base']:.4g} -> {best['new']:.4g} ({best['new'] / best['base']:.2f}x)"
            f"{'' if same else '  FINAL POSITIONS DIFFER'}",
            flush=True,
        )


if __name__ == "__main__":
    main()
