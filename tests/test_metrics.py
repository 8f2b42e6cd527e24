"""Formation metrics (docs/metrics.md) on hand-built lines with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hitabc.formations.metrics import FORMATIONS, Thresholds, formation_metrics

GOAL = (0.0, 100.0)  # straight up from the Head at the origin


def line(
    formation: str, n: int, gap: float = 2.0, tilt_deg: float = 0.0, bend: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """Head at the origin facing the goal, then n agents (the last is the Tail) at `gap`
    along the formation's direction turned by `tilt_deg`; `bend` pushes the middle agent
    sideways. Everyone faces like the Head."""
    angle = math.radians(90.0 + FORMATIONS[formation][1] + tilt_deg)
    u = np.array([math.cos(angle), math.sin(angle)])
    pos = np.array([k * gap * u for k in range(n + 1)])
    pos[(n + 1) // 2] += bend * np.array([-u[1], u[0]])
    return pos, np.full(n + 1, math.pi / 2)


def metrics(pos: np.ndarray, heading: np.ndarray, formation: str = "column"):
    return formation_metrics(pos, heading, 0, len(pos) - 1, GOAL, FORMATIONS[formation][1])


@pytest.mark.parametrize("formation", sorted(FORMATIONS))
def test_a_perfect_line_of_every_formation_is_formed(formation: str) -> None:
    m = metrics(*line(formation, 12), formation)
    assert m.ok(Thresholds())
    assert m.line_deviation == pytest.approx(0.0, abs=1e-9)
    assert m.ideal_deviation == pytest.approx(0.0, abs=1e-9)
    assert m.line_angle_deg == pytest.approx(0.0, abs=1e-9)
    assert m.spacing_cv == pytest.approx(0.0, abs=1e-9)
    assert (m.min_gap, m.max_gap) == (pytest.approx(2.0), pytest.approx(2.0))


def test_a_long_line_a_few_degrees_off_is_straight_and_formed() -> None:
    """Straightness is measured from the Head-Tail line; the direction is the angle: a line
    of 100 agents 3 degrees off lies about 10 units off the ideal line, which is reported."""
    m = metrics(*line("column", 100, tilt_deg=3.0))
    assert m.line_deviation == pytest.approx(0.0, abs=1e-9)
    assert m.line_angle_deg == pytest.approx(3.0)
    assert m.ideal_deviation == pytest.approx(200 * math.sin(math.radians(3.0)))
    assert m.ok(Thresholds())
    assert not metrics(*line("column", 100, tilt_deg=6.0)).ok(Thresholds())


def test_a_bent_line_is_not_straight() -> None:
    m = metrics(*line("row", 10, bend=1.5), "row")
    assert m.line_deviation == pytest.approx(1.5)
    assert not m.ok(Thresholds())


def test_uneven_spacing_and_a_misplaced_tail_fail() -> None:
    pos, heading = line("column", 6)
    pos[2] = pos[1] + 0.5 * (pos[2] - pos[1])  # a gap of 1 and one of 3
    uneven = metrics(pos, heading)
    assert uneven.spacing_cv > 0 and uneven.min_gap == pytest.approx(1.0)
    pos, heading = line("column", 6)
    pos[[3, 6]] = pos[[6, 3]]  # the Tail in the middle
    assert not metrics(pos, heading).tail_at_end


def test_facing_and_orientation() -> None:
    pos, heading = line("echelon_left", 5)
    heading[0] += math.radians(20)
    m = metrics(pos, heading, "echelon_left")
    assert m.head_facing_deg == pytest.approx(20.0)
    assert m.orientation_deg == pytest.approx(20.0)
    assert not m.ok(Thresholds())
