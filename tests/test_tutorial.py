"""docs/tutorial.md runs: every `$ hitabc ...` command in its console blocks is executed from
the repository's root, in order, and its output must match the documented output once
numbers (timings, rates, sample counts that vary with the machine) are masked."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
TUTORIAL = ROOT / "docs" / "tutorial.md"
HITABC = Path(sys.executable).with_name("hitabc")


def steps() -> list[tuple[str, list[str]]]:
    """(command, documented output lines) for each command of the tutorial, in order."""
    out: list[tuple[str, list[str]]] = []
    for block in re.findall(r"```console\n(.*?)```", TUTORIAL.read_text("utf-8"), re.S):
        for line in block.rstrip("\n").split("\n"):
            if line.startswith("$ "):
                out.append((line[2:], []))
            elif out:
                out[-1][1].append(line)
    return out


def masked(line: str) -> str:
    return re.sub(r"\d[\d,]*(\.\d+)?", "N", line).rstrip()


def test_the_tutorial_has_commands() -> None:
    assert len(steps()) >= 9


@pytest.mark.skipif(shutil.which(str(HITABC)) is None, reason="hitabc is not installed")
def test_every_tutorial_command_prints_what_the_tutorial_shows(tmp_path: Path) -> None:
    out_dir = ROOT / "out"
    out_dir.mkdir(exist_ok=True)
    for command, documented in steps():
        words = command.split()
        assert words[0] == "hitabc", command
        # One stream, unbuffered, so that progress on stderr interleaves as a user sees it.
        result = subprocess.run(
            [str(HITABC), *words[1:]],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            timeout=300,
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )
        shown = result.stdout.rstrip("\n").split("\n") if result.stdout.strip() else []
        shown = [s for s in shown if s.strip() != "training"]  # the progress bar's label
        expected_error = any("error[" in line for line in documented)
        assert (result.returncode != 0) == expected_error, (command, result.stdout)
        doc = [d for d in documented if d != "..."]
        if "..." in documented:
            shown = shown[: len(doc)]
        # Lines that report the machine's speed or the learner's sample counts vary; the
        # rest, numbers masked, must be what the tutorial shows.
        assert [masked(s) for s in shown] == [masked(d) for d in doc], command
