"""The pictures of a run show the scenario's world: obstacles (discs and boxes, in grey)
and markers at their positions (`hitabc run --plot/--gif`, runtime/plot.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from conftest import ROOT, run_cli
from PIL import Image

from hitabc.runtime.plot import plot_run

GREY = (168, 159, 145)  # the obstacles' fill, OBSTACLE_FILL
GOLD = (255, 215, 0)  # the markers' stars


def _count(path: Path, rgb: tuple[int, int, int]) -> int:
    pixels = np.asarray(Image.open(path).convert("RGB"))
    return int(np.count_nonzero(np.all(pixels == rgb, axis=-1)))


def _plot(path: Path, obstacles: tuple[np.ndarray, np.ndarray] | None) -> None:
    pos = np.array([[10.0, 10.0], [20.0, 12.0]])
    plot_run(
        str(path), pos, np.zeros(2), pos + 1, np.zeros(2), np.zeros(2, dtype=int), {0: "A"},
        {"Home": (40.0, 40.0)}, obstacles=obstacles,
    )  # fmt: skip


def test_plot_run_draws_discs_and_boxes(tmp_path: Path) -> None:
    plain, drawn = tmp_path / "plain.png", tmp_path / "drawn.png"
    _plot(plain, None)
    _plot(drawn, (np.array([[30.0, 20.0, 4.0]]), np.array([[5.0, 30.0, 15.0, 34.0]])))
    assert _count(plain, GREY) == 0
    assert _count(drawn, GREY) > 500  # a disc of radius 4 and a 10 x 4 box, in both panels


def test_plot_run_bounds_take_in_a_far_obstacle(tmp_path: Path) -> None:
    """An obstacle beyond every agent and marker is drawn whole, not cut off."""
    far = tmp_path / "far.png"
    _plot(far, (np.array([[90.0, 90.0, 5.0]]), np.zeros((0, 4))))
    near = tmp_path / "near.png"
    _plot(near, (np.array([[30.0, 30.0, 5.0]]), np.zeros((0, 4))))
    # The far disc shrinks with the larger bounds, but is there.
    assert 0 < _count(far, GREY) < _count(near, GREY)


def test_run_plot_of_a_scenario_shows_its_obstacles_and_markers(tmp_path: Path) -> None:
    png = tmp_path / "forage.png"
    result = run_cli(
        "run", str(ROOT / "specs" / "forage" / "trainer.hitab"), "--scenario", "Forage",
        "--steps", "20", "-q", "--plot", str(png),
    )  # fmt: skip
    assert result.exit_code in (0, 1), result.output
    assert _count(png, GREY) > 1000 and _count(png, GOLD) > 20
