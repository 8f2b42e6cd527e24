"""Whether the formations hold: run each formation x Mid count x seed of a library until the
metrics of docs/metrics.md first pass (checked every 10 ticks and when the formation reports
Done), then go on HOLD more ticks checking them every tick. A run succeeds only when they
passed at every one of those ticks. Prints one line per run and a table per cell.

    python scripts/hold_check.py LIBRARY --mids 1,3,20 --seeds 7301-7305 [--hold 300]
        [--steps 10000] [--formations column,row,...] [-j 2]
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import numpy as np

from hitabc.formations.metrics import FORMATIONS, Thresholds, formation_metrics
from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario

_LIBRARY: dict[str, Any] = {}


def _init(path: str) -> None:
    with open(path, encoding="utf-8") as f:
        _LIBRARY.update(json.load(f))


def run(job: tuple[str, int, int, int, int]) -> dict[str, Any]:
    formation, mids, seed, steps, hold = job
    entry, angle = FORMATIONS[formation]
    program = RuntimeProgram(_LIBRARY)
    scenario = build_scenario(program, entry, {"Mid": mids}, np.random.default_rng(seed))
    engine = Engine(program, scenario)
    world = scenario.world
    head = int(np.flatnonzero(world.group == 0)[0])
    tail = int(np.flatnonzero(world.group == 1)[0])
    goal = next(iter(world.markers.values()))
    thresholds = Thresholds()

    def ok() -> bool:
        m = formation_metrics(world.pos, world.heading, head, tail, goal, angle)
        return bool(m.ok(thresholds))

    formed = None
    for k in range(1, steps + 1):
        engine.step()
        if (k % 10 == 0 or engine.top_done()) and ok():
            formed = k
            break
    broke = None
    if formed is not None:
        for j in range(1, hold + 1):
            engine.step()
            if not ok():
                broke = j
                break
    return {
        "formation": formation,
        "mids": mids,
        "seed": seed,
        "formed": formed,
        "broke_after": broke,
        "held": formed is not None and broke is None,
        "done_at_end": engine.top_done(),
    }


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("library")
    ap.add_argument("--mids", default="1,3,20")
    ap.add_argument("--seeds", default="7301-7305")
    ap.add_argument("--hold", type=int, default=300)
    ap.add_argument("--steps", type=int, default=10000)
    ap.add_argument("--formations", default=",".join(FORMATIONS))
    ap.add_argument("-j", "--jobs", type=int, default=2)
    a = ap.parse_args(argv)
    jobs = [
        (f, m, s, a.steps, a.hold)
        for f in a.formations.split(",")
        for m in [int(x) for x in a.mids.split(",")]
        for s in _seeds(a.seeds)
    ]
    with ProcessPoolExecutor(a.jobs, initializer=_init, initargs=(a.library,)) as pool:
        rows = list(pool.map(run, jobs))
    cells: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for r in rows:
        print(json.dumps(r), flush=True)
        cells.setdefault((r["formation"], r["mids"]), []).append(r)
    print("| formation | Mids | runs | formed | held |")
    print("|---|---:|---:|---:|---:|")
    for (f, m), rs in cells.items():
        formed = sum(r["formed"] is not None for r in rs)
        held = sum(r["held"] for r in rs)
        print(f"| {f} | {m} | {len(rs)} | {formed} | {held} |")
    print(f"held {sum(r['held'] for r in rows)} of {len(rows)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
