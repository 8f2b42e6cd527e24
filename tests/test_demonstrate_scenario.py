"""`hitabc demonstrate --scenario`: the trainer's rules play the human in the scenario's
world (its field, markers, obstacles and placement), and the CSV written is the one
docs/demonstrations.md describes."""

from __future__ import annotations

import csv
import math
from pathlib import Path

from conftest import ROOT, run_cli

TRAINER = ROOT / "specs" / "forage" / "trainer.hitab"
HEADER = ["behavior", "episode", "step", "agent", "state", "next_state", "kind"]


def _demonstrate(out: Path) -> list[dict[str, str]]:
    result = run_cli(
        "demonstrate", str(TRAINER), "-b", "Fetch", "--scenario", "Forage", "--episodes", "1",
        "--rounds", "1", "--steps", "600", "--seed", "100", "--before", "-o", str(out),
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert f"-> {out}" in result.output
    with out.open(newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == [*HEADER, "DistanceTo(X)", "Obstacle"]
        return list(reader)


def test_demonstrate_scenario_writes_the_trainers_samples_in_the_scenarios_world(
    tmp_path: Path,
) -> None:
    rows = _demonstrate(tmp_path / "Fetch.csv")
    assert rows and {r["behavior"] for r in rows} == {"Fetch"}
    assert {r["kind"] for r in rows} == {"switch", "continuation"}
    # The scenario places 4 robots (`place Robot 4`), not the paper's default team.
    assert {r["agent"] for r in rows} == {"0", "1", "2", "3"}
    # Every robot starts in the nest's square (5..25) and fetches from the food patch drawn
    # in (65..90): the first distance each reads lies between the nearest and farthest
    # corners of the two squares.
    firsts = [r for r in rows if r["state"] == "Start" and r["step"] == "1"]
    assert len(firsts) == 4
    for r in firsts:
        assert 40 * math.sqrt(2) <= float(r["DistanceTo(X)"]) <= 85 * math.sqrt(2)
    # The switches are the trainer's rule: near the target, or nearly there and blocked.
    done = [r for r in rows if r["next_state"] == "Done"]
    assert done
    for r in done:
        d, blocked = float(r["DistanceTo(X)"]), float(r["Obstacle"])
        assert r["state"] == "MoveToward" and r["kind"] == "switch"
        assert d < 5 or (d < 12 and blocked == 1.0)
        # --before: the tick before each switch, a continuation of the same agent.
        before = [
            b for b in rows
            if b["agent"] == r["agent"] and int(b["step"]) == int(r["step"]) - 1
            and b["state"] == "MoveToward" and b["kind"] == "continuation"
        ]  # fmt: skip
        assert before, r


def test_demonstrate_scenario_is_reproducible(tmp_path: Path) -> None:
    _demonstrate(tmp_path / "a.csv")
    _demonstrate(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
