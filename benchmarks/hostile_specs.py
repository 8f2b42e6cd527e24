"""Large but valid (and large and wrong) specs, to check that checking and compiling stay
linear in the input (docs/reliability.md). Prints seconds per shape and size.

    python benchmarks/hostile_specs.py [LINES]      (default 100000)
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

HEADER = """hitab 1
agent Robot {
    atomic  Forward, Stop
    feature DistanceTo(X)
}
target Goal = marker "HomeBase"
"""


def many_behaviors(lines: int) -> str:
    """Behaviors of 10 lines each, each running the one before it."""
    out = [HEADER]
    for i in range(lines // 10):
        inner = f"B{i - 1}" if i else "Forward"
        out.append(
            f"behavior B{i} for Robot {{\n    states Go = {inner}, Done\n"
            "    features DistanceTo(Goal)\n    transitions {\n        Start -> Go\n"
            f"        Go -> Done when DistanceTo(Goal) < {i % 50 + 1}\n"
            "    }\n}\n\n"
        )
    return "".join(out)


def many_states(lines: int) -> str:
    """One behavior with a state per line and a transition per line."""
    n = lines // 2
    states = ",\n".join(f"        S{i} = Forward" for i in range(n))
    rules = "\n".join(f"        S{i} -> S{i + 1} when DistanceTo(Goal) > {i}" for i in range(n - 1))
    return (
        HEADER + f"behavior Wide for Robot {{\n    states\n{states},\n        Done\n"
        f"    features DistanceTo(Goal)\n    transitions {{\n        Start -> S0\n{rules}\n"
        "    }\n}\n"
    )


def many_targets(lines: int) -> str:
    return HEADER + "".join(f'target T{i} = marker "M{i}"\n' for i in range(lines))


def many_errors(lines: int) -> str:
    """A line of an unknown state, again and again: one error per line."""
    rules = "\n".join(f"        Go -> Nowhere{i}" for i in range(lines))
    return (
        HEADER + "behavior Bad for Robot {\n    states Go = Forward, Done\n"
        f"    transitions {{\n        Start -> Go\n{rules}\n    }}\n}}\n"
    )


SHAPES: dict[str, Callable[[int], str]] = {
    "many behaviors": many_behaviors,
    "many states": many_states,
    "many targets": many_targets,
    "many errors": many_errors,
}


def measure(text: str, folder: Path) -> tuple[float, float, float, int]:
    """(seconds to check, seconds to compile or 0, CPU seconds of both, diagnostics)."""
    from hitabc.compiler import compile_program
    from hitabc.core.diagnostics import render_text
    from hitabc.model.check import check

    path = folder / "big.hitab"
    path.write_text(text)
    cpu = time.process_time()
    start = time.perf_counter()
    result = check([str(path)])
    render_text(result.diagnostics, result.sources)
    checked = time.perf_counter() - start
    if not result.ok:
        return checked, 0.0, time.process_time() - cpu, len(result.diagnostics)
    start = time.perf_counter()
    compile_program(result.program)
    return checked, time.perf_counter() - start, time.process_time() - cpu, 0


def main() -> None:
    lines = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in SHAPES.items():
            text = make(lines)
            checked, compiled, cpu, diags = measure(text, Path(tmp))
            print(
                f"{name:15} {text.count(chr(10)):>8} lines  check {checked:6.2f} s  "
                f"compile {compiled:6.2f} s  (CPU {cpu:6.2f} s)  diagnostics {diags}",
                flush=True,
            )


if __name__ == "__main__":
    main()
