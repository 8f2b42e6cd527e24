"""`hitabc studio SPEC --scenario NAME` with a scenario declaration: the studio lays out the
scenario's world (field, markers at their positions, obstacles, placement) for every
episode; an entry behavior's name still runs it in the paper's world."""

from __future__ import annotations

from typing import Any

import pytest
from conftest import ROOT, run_cli

from hitabc.compiler.pipeline import library_from
from hitabc.studio.session import StudioSession

FORAGE = ROOT / "specs" / "forage" / "trainer.hitab"
GOHOME = ROOT / "tests" / "specs" / "studio" / "gohome.hitab"


def _layout(scene: dict[str, Any]) -> None:
    """The Forage scenario's world, as the page is sent it."""
    assert (scene["width"], scene["height"]) == (100.0, 100.0)
    assert scene["markers"]["Nest"] == [15.0, 15.0]
    fx, fy = scene["markers"]["Food"]
    assert 65 <= fx <= 90 and 65 <= fy <= 90
    assert scene["obstacles"] == [[45.0, 45.0, 8.0]]
    assert scene["boxes"] == [[20.0, 55.0, 35.0, 60.0]]
    assert scene["scenario"] == "Forage" and scene["entry"] == "Forage"
    assert len(scene["group"]) == 4  # `place Robot 4`


def test_a_session_lays_out_its_scenarios_world_every_episode() -> None:
    lib = library_from(str(FORAGE))
    s = StudioSession(lib, "Forage", {}, behavior="Fetch", scenario="Forage")
    _layout(s.scene())
    frame = s.frame()
    # The robots start on the scenario's grid at the nest, (5, 5) to (25, 25).
    assert all(5 <= x <= 25 for x in frame["x"]) and all(5 <= y <= 25 for y in frame["y"])
    food = s.scene()["markers"]["Food"]
    s.reset()  # the next seed: the food patch is drawn anew, the layout kept
    _layout(s.scene())
    assert s.scene()["markers"]["Food"] != food


def test_agents_override_the_scenarios_counts() -> None:
    lib = library_from(str(FORAGE))
    s = StudioSession(lib, "Forage", {"Robot": 6}, behavior="Fetch", scenario="Forage")
    assert len(s.scene()["group"]) == 6


@pytest.fixture()
def served(monkeypatch: pytest.MonkeyPatch) -> list[Any]:
    """The studios `hitabc studio` would serve, caught instead of served."""
    caught: list[Any] = []
    monkeypatch.setattr(
        "hitabc.cli.studio_commands._serve", lambda studio, *a: caught.append(studio)
    )
    return caught


def test_studio_command_takes_a_scenario_declaration(served: list[Any]) -> None:
    result = run_cli("studio", str(FORAGE), "--scenario", "Forage", "--train", "Fetch")
    assert result.exit_code == 0, result.output
    (studio,) = served
    _layout(studio.session.scene())


def test_studio_command_still_takes_an_entry_behavior(served: list[Any]) -> None:
    result = run_cli("studio", str(GOHOME), "--scenario", "GoHome", "--train", "GotoAvoid")
    assert result.exit_code == 0, result.output
    (studio,) = served
    scene = studio.session.scene()
    assert scene["scenario"] is None and scene["entry"] == "GoHome"
    assert scene["boxes"] == [] and scene["obstacles"] == []
