"""What `demonstrate` prints when its CSV is written: the text report, or (`--json`) the same
as one object."""

from __future__ import annotations

import click

from hitabc.cli.app import echo_json
from hitabc.core.fileio import is_stdout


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
