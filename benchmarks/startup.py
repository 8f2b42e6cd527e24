"""Start-up of the command line: wall time of `hitabc --help` and `hitabc validate` of the
shipped formations, and what `python -X importtime` says they import.

With --before DIR (a source tree of another hitabc, e.g. `git archive` of an older commit
unpacked there; a link hitabc/grammars -> grammars is made in it), each command also runs from that tree, alternating with this one, so that
both see the same machine; the table gives both and their ratio.

    .venv/bin/python benchmarks/startup.py [--repeat 15] [--before /tmp/hitabc-before]

Each run is `python -c "from hitabc.cli import main; main()" ARGS` with PYTHONPATH set to
the tree, from this checkout (its specs). Times are medians over the repeats (and the
fastest); the first run of each tree is a warm-up (it fills the cache folder and the OS file
cache) and is not counted. The import total is the sum of every module's own time in one
`-X importtime` run.

The children write and read bytecode (__pycache__) as an installed copy does, whatever
PYTHONDONTWRITEBYTECODE says; --dont-write-bytecode keeps it set, so that every run compiles
every module of the tree from its source (its __pycache__ folders are removed first, since
Python still reads bytecode it finds; otherwise the warm-up run writes the bytecode).

The first run of a fresh install has no cache folder yet: --cold N also runs each command N
times from this tree with an empty cache folder each time (XDG_CACHE_HOME set to a new
temporary folder; that run builds the parser's tables and compiles the record classes, and
writes both), and once with HITABC_NO_CACHE=1 (nothing read or written); each output must be
the warm run's, byte for byte, with the same exit code.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
COMMANDS = {
    "hitabc --help": ["--help"],
    "hitabc validate formations.hitab": ["validate", "specs/formations/formations.hitab"],
}
HEAVY = (
    "networkx",
    "numpy",
    "scipy",
    "sklearn",
    "matplotlib",
    "pykdtree",
    "joblib",
    "hitabc.runtime",
    "hitabc.compiler",
    "hitabc.learning",
    "hitabc.render",
    "pygls",
)
#: --dont-write-bytecode: leave PYTHONDONTWRITEBYTECODE to the children.
KEEP_DONT_WRITE_BYTECODE = False
PROGRAM = "import sys; from hitabc.cli import main; sys.argv[0] = 'hitabc'; main()"


def run(
    tree: Path, args: list[str], importtime: bool = False, env_extra: dict[str, str] | None = None
) -> subprocess.CompletedProcess:
    # -P: the current folder (this checkout) is not put before PYTHONPATH.
    env = dict(os.environ, PYTHONPATH=str(tree), **(env_extra or {}))
    if not KEEP_DONT_WRITE_BYTECODE:
        env.pop("PYTHONDONTWRITEBYTECODE", None)
    flags = ["-X", "importtime"] if importtime else []
    return subprocess.run(
        [sys.executable, "-P", *flags, "-c", PROGRAM, *args],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
    )


def prepare(tree: Path) -> None:
    """A source tree keeps the grammar at grammars/, installed as hitabc.grammars: link it."""
    link = tree / "hitabc" / "grammars"
    if not link.exists():
        link.symlink_to(tree / "grammars", target_is_directory=True)


def wall(
    tree: Path, args: list[str], env_extra: dict[str, str] | None = None
) -> tuple[float, float]:
    """(wall seconds, CPU seconds of the child: user + system). On a busy machine the CPU
    time is the steadier of the two."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    out = run(tree, args, env_extra=env_extra)
    elapsed = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if out.returncode != 0:
        raise SystemExit(f"{tree}: hitabc {' '.join(args)} failed:\n{out.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return elapsed, cpu


def imports(tree: Path, args: list[str]) -> tuple[float, list[str]]:
    """(seconds of import in total, the heavy top-level packages imported)."""
    err = run(tree, args, importtime=True).stderr
    total = 0
    names = []
    for line in err.splitlines():
        m = re.match(r"import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)", line)
        if m:
            total += int(m.group(1))
            names.append(m.group(4))
    heavy = sorted({h for h in HEAVY for n in names if n == h or n.startswith(h + ".")})
    return total / 1e6, heavy


def cold(n: int) -> None:
    """Each command from this tree with no cache folder (a fresh install's first run)."""
    print("\n| command | cache | wall, median (fastest) | CPU, median (least) | output as warm |")
    print("|---|---|---|---|---|")
    for label, cmd in COMMANDS.items():
        warm = run(ROOT, cmd)
        for name, runs in (("empty folder (first run)", n), ("off", 1)):
            times, same = [], True
            for _ in range(runs):
                with tempfile.TemporaryDirectory() as a, tempfile.TemporaryDirectory() as b:
                    # one first run for the output, another for the time
                    check_env, time_env = (
                        ({"XDG_CACHE_HOME": a}, {"XDG_CACHE_HOME": b})
                        if name != "off"
                        else ({"HITABC_NO_CACHE": "1"}, {"HITABC_NO_CACHE": "1"})
                    )
                    out = run(ROOT, cmd, env_extra=check_env)
                    same = same and (out.stdout, out.stderr, out.returncode) == (
                        warm.stdout,
                        warm.stderr,
                        warm.returncode,
                    )
                    times.append(wall(ROOT, cmd, time_env))
            walls, cpus = [w for w, _ in times], [c for _, c in times]
            print(
                f"| `{label}` | {name} | {statistics.median(walls):.3f} s ({min(walls):.3f} s) "
                f"| {statistics.median(cpus):.3f} s ({min(cpus):.3f} s) | {'yes' if same else 'NO'} |"
            )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--cold", type=int, default=0, help="runs with an empty cache folder")
    ap.add_argument("--before", type=Path, help="source tree of the hitabc to compare with")
    ap.add_argument(
        "--dont-write-bytecode",
        action="store_true",
        help="keep PYTHONDONTWRITEBYTECODE for the children (each run compiles every module)",
    )
    args = ap.parse_args()
    global KEEP_DONT_WRITE_BYTECODE
    KEEP_DONT_WRITE_BYTECODE = args.dont_write_bytecode
    trees = {"after": ROOT}
    if args.before:
        trees = {"before": args.before.resolve(), "after": ROOT}
        prepare(trees["before"])
    if KEEP_DONT_WRITE_BYTECODE:
        for tree in trees.values():
            for folder in [
                *tree.glob("hitabc/**/__pycache__"),
                *tree.glob("runtime/**/__pycache__"),
            ]:
                shutil.rmtree(folder, ignore_errors=True)
    load = os.getloadavg()[0]
    bytecode = "compiled on every run" if KEEP_DONT_WRITE_BYTECODE else "read from __pycache__"
    print(
        f"python {sys.version.split()[0]}, {args.repeat} runs each, medians (fastest); "
        f"load average {load:.1f} on {os.cpu_count()} CPUs; bytecode {bytecode}\n"
    )
    rows = []
    for label, cmd in COMMANDS.items():
        runs: dict[str, list[tuple[float, float]]] = {name: [] for name in trees}
        for tree in trees.values():
            wall(tree, cmd)  # warm-up
        for _ in range(args.repeat):
            for name, tree in trees.items():
                runs[name].append(wall(tree, cmd))
        for name, tree in trees.items():
            total, heavy = imports(tree, cmd)
            walls = [w for w, _ in runs[name]]
            cpus = [c for _, c in runs[name]]
            rows.append(
                (
                    label,
                    name,
                    statistics.median(walls),
                    min(walls),
                    statistics.median(cpus),
                    min(cpus),
                    total,
                    heavy,
                )
            )
    print(
        "| command | tree | wall, median (fastest) | CPU, median (least) "
        "| imports (-X importtime) | heavy packages imported |"
    )
    print("|---|---|---|---|---|---|")
    for label, name, wmed, wmin, cmed, cmin, total, heavy in rows:
        print(
            f"| `{label}` | {name} | {wmed:.3f} s ({wmin:.3f} s) | {cmed:.3f} s ({cmin:.3f} s) "
            f"| {total:.3f} s | {', '.join(heavy) or 'none'} |"
        )
    if args.before:
        print()
        for label in COMMANDS:
            b = next(r for r in rows if r[0] == label and r[1] == "before")
            a = next(r for r in rows if r[0] == label and r[1] == "after")
            print(
                f"{label}: before/after wall {b[2] / a[2]:.1f}x, CPU {b[4] / a[4]:.1f}x, "
                f"imports {b[6] / a[6]:.1f}x"
            )
    if args.cold:
        cold(args.cold)


if __name__ == "__main__":
    main()
