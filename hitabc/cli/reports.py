"""The JSON reports of the commands that run behaviors (`--json`): what the text reports
say, as one object each."""

from __future__ import annotations

from typing import Any

import click

from hitabc.cli.app import echo_json
from hitabc.core.fileio import is_stdout


def run_json(behavior: str, result: Any) -> dict[str, object]:
    """`run --json`: what the text report says, as one object."""
    behaviors, states = result.engine.leaf_names()
    tally: dict[str, int] = {}
    for b, s in zip(behaviors, states, strict=True):
        tally[f"{b} / {s}"] = tally.get(f"{b} / {s}", 0) + 1
    return {
        "behavior": behavior,
        "done": bool(result.done),
        "steps": int(result.steps),
        "agents": int(result.engine.world.n),
        "seconds": round(float(result.seconds), 3),
        "leaves": dict(sorted(tally.items())),
    }


def demo_report(
    behavior: str,
    samples: int,
    rounds: int,
    output: str,
    missing: list[tuple[str, str]],
    as_json: bool,
) -> None:
    """What `demonstrate` prints when the CSV is written (on stderr when the CSV is stdout)."""
    if as_json and not is_stdout(output):
        never = [[a, b] for a, b in missing]
        echo_json(
            {"behavior": behavior, "samples": samples, "rounds": rounds, "output": output}
            | {"never_demonstrated": never}
        )
        return
    click.echo(
        f"{behavior}: {samples} samples in {rounds} round(s) -> {output}", err=is_stdout(output)
    )
    if missing:
        shown = ", ".join(f"{a} -> {b}" for a, b in missing)
        click.echo(
            f"note: {behavior}: rules never demonstrated in training mode: {shown}", err=True
        )
