"""The built-in feature `Finished`: a behavior's own done flag, which tells a restart after
finishing from a first start (docs/language.md, docs/execution.md)."""

from __future__ import annotations

from pathlib import Path

import hitabc

SPEC = """hitab 1
agent Robot {
    atomic Forward, Stop
    feature Obstacle
}
behavior Loop for Robot {
    states   Forward, Stop, Done
    features Finished
    transitions {
        Start   -> Stop when Finished > 0.5
        Start   -> Forward
        Forward -> Done
    }
}
"""


def _library(tmp_path: Path) -> hitabc.Library:
    spec = tmp_path / "loop.hitab"
    spec.write_text(SPEC)
    return hitabc.compile([str(spec)])


def test_finished_compiles_to_the_finished_kind(tmp_path: Path) -> None:
    lib = _library(tmp_path)
    (instance,) = lib.data.instances
    assert [f.kind for f in instance.features] == ["finished"]


def test_a_first_start_reads_0_and_a_restart_after_done_reads_1(tmp_path: Path) -> None:
    lib = _library(tmp_path)
    # Tick 1: Start -> Forward (Finished 0); tick 2: Forward -> Done, back to Start with the
    # flag set; tick 3: Start -> Stop (Finished 1), where it stays.
    first = lib.run("Loop", agents=1, steps=1, until_done=False)
    assert first.states == ["Forward"]
    later = lib.run("Loop", agents=1, steps=10, until_done=False)
    assert later.states == ["Stop"]
    assert later.done
