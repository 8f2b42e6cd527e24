"""Trajectory fingerprints of the vectorised executor: one sha256 digest per case over every
tick's positions, headings and HFA stacks, so a speed change can be shown to leave every
run bit for bit the same (compare the printed digests before and after).

    .venv/bin/python benchmarks/fingerprint.py                 # every case (a few minutes)
    .venv/bin/python benchmarks/fingerprint.py --quick         # the benchmark cases only
    .venv/bin/python benchmarks/fingerprint.py --check FILE    # compare with saved output

Cases: the runtime benchmark's two workloads (benchmarks/runtime.py) at 1k and 10k agents
for 200 ticks, and the trained formations Column, Row, EchelonLeft and EchelonRight with
3, 20 and 100 Mids for 2,000 ticks, seeds 0-2, started as `hitabc eval` starts them."""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
BENCH_SPEC = HERE / "specs" / "bench.hitab"
FORMATION_SPEC = ROOT / "specs" / "formations" / "formations.hitab"
FORMATION_DEMOS = ROOT / "specs" / "formations" / "demos"


def _hitabc(*args: str) -> None:
    subprocess.run(
        [sys.executable, "-c", "from hitabc.cli import main; main()", *args],
        check=True,
        capture_output=True,
        text=True,
    )


def trained_formations(workdir: Path) -> Path:
    """The formations compiled and trained from the shipped demonstrations, as the
    tutorial does it."""
    compiled, trained = workdir / "formations.json", workdir / "trained.json"
    _hitabc("compile", str(FORMATION_SPEC), "-o", str(compiled))
    _hitabc("train", str(compiled), "--demos", str(FORMATION_DEMOS), "-o", str(trained))
    return trained


def digest(case: dict) -> str:
    """Run one case and hash the world and the HFA stacks after every tick."""
    import numpy as np

    from hitabc.runtime.engine import Engine
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.scenario import build_scenario

    if case["kind"] == "bench":
        from hitabc.compiler import compile_program
        from hitabc.model.check import load_valid

        program = RuntimeProgram(compile_program(load_valid([str(BENCH_SPEC)]).program))
        agents = case["agents"]
        scenario = build_scenario(
            program,
            case["entry"],
            {"Mid": agents - 2},
            np.random.default_rng(case["seed"]),
            spacing=16.0,
        )
    else:
        program = RuntimeProgram(json.loads(Path(case["library"]).read_text()))
        scenario = build_scenario(
            program, case["entry"], {"Mid": case["mids"]}, np.random.default_rng(case["seed"])
        )
    engine = Engine(program, scenario)
    world = scenario.world
    h = hashlib.sha256()
    for _ in range(case["ticks"]):
        engine.step()
        for a in (
            world.pos,
            world.heading,
            engine.agents.inst,
            engine.agents.state,
            engine.agents.done,
            engine.agents.depth,
            engine.ctls.inst,
            engine.ctls.state,
            engine.ctls.done,
            engine.ctls.depth,
        ):
            h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def cases(quick: bool, library: Path | None) -> list[dict]:
    out = [
        dict(kind="bench", entry=e, agents=n, seed=0, ticks=200)
        for e in ("BenchMove", "BenchSpread")
        for n in (1000, 10_000)
    ]
    if not quick:
        out += [
            dict(kind="formation", entry=e, mids=m, seed=s, ticks=2000, library=str(library))
            for e in ("Column", "Row", "EchelonLeft", "EchelonRight")
            for m in (3, 20, 100)
            for s in range(3)
        ]
    return out


def name(case: dict) -> str:
    if case["kind"] == "bench":
        return f"{case['entry']} agents={case['agents']} ticks={case['ticks']}"
    return f"{case['entry']} mids={case['mids']} seed={case['seed']} ticks={case['ticks']}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="the benchmark cases only")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--check", type=Path, help="saved output to compare with")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        library = None if args.quick else trained_formations(Path(tmp))
        todo = cases(args.quick, library)
        with ProcessPoolExecutor(args.jobs) as pool:
            lines = [f"{name(c)} {d}" for c, d in zip(todo, pool.map(digest, todo), strict=True)]
    for line in lines:
        print(line, flush=True)
    if args.check:
        saved = set(args.check.read_text().splitlines())
        bad = [line for line in lines if line not in saved]
        print(f"{len(lines) - len(bad)} of {len(lines)} digests match {args.check}")
        if bad:
            sys.exit(1)


if __name__ == "__main__":
    main()
