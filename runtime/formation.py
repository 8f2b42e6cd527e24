"""Formation quality relative to the goal (docs/metrics.md): the Head faces the goal, every
other agent lies on the formation's line through the Head, evenly spaced, oriented like the
Head, with the Tail at the far end."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hitabc.runtime.spatial import take_rows

#: formation -> (entry behavior of the shipped specs, angle goal-Head-line in degrees, ccw)
FORMATIONS: dict[str, tuple[str, float]] = {
    "column": ("Column", 180.0),
    "row": ("Row", 90.0),
    "echelon_left": ("EchelonLeft", 135.0),
    "echelon_right": ("EchelonRight", -135.0),
}


@dataclass(frozen=True)
class Thresholds:
    head_facing_deg: float = 10.0
    line_deviation: float = 1.0  # world units, largest distance from the Head-Tail line
    line_angle_deg: float = 5.0  # direction Head->Tail against the formation's angle
    spacing_cv: float = 0.35  # std / mean of neighbour gaps along the line
    min_gap: float = 0.9  # no two consecutive agents closer than this
    orientation_deg: float = 12.0  # every agent's heading against the Head's


@dataclass(frozen=True)
class FormationMetrics:
    head_facing_deg: float
    line_deviation: float
    line_angle_deg: float
    spacing_cv: float
    min_gap: float
    max_gap: float
    orientation_deg: float
    tail_at_end: bool
    #: largest distance from the ideal line (through the Head at the formation's angle):
    #: reported, not a criterion (line_deviation and line_angle_deg together bound it)
    ideal_deviation: float = 0.0

    def ok(self, t: Thresholds) -> bool:
        return (
            self.head_facing_deg <= t.head_facing_deg
            and self.line_deviation <= t.line_deviation
            and self.line_angle_deg <= t.line_angle_deg
            and self.spacing_cv <= t.spacing_cv
            and self.min_gap >= t.min_gap
            and self.orientation_deg <= t.orientation_deg
            and self.tail_at_end
        )

    def as_dict(self) -> dict[str, float | bool]:
        return asdict(self)


def _angle_deg(a: float) -> float:
    """|a| wrapped into [0, 180] degrees, for a in radians."""
    return abs(math.degrees(math.remainder(a, 2 * math.pi)))


def formation_metrics(
    pos: np.ndarray,
    heading: np.ndarray,
    head: int,
    tail: int,
    goal: tuple[float, float],
    angle_deg: float,
) -> FormationMetrics:
    """Metrics of one formation: agent `head` and `tail` by index; all rows of pos belong
    to it."""
    hp = pos[head]
    to_goal = np.asarray(goal, dtype=np.float64) - hp
    g = math.atan2(to_goal[1], to_goal[0])
    facing = _angle_deg(float(heading[head]) - g)
    line = g + math.radians(angle_deg)
    u = np.array([math.cos(line), math.sin(line)])
    rel = pos - hp
    along = rel @ u
    others = np.arange(len(pos)) != head
    ideal = float(np.abs(rel @ np.array([-u[1], u[0]]))[others].max(initial=0.0))
    tv = pos[tail] - hp
    line_angle = _angle_deg(math.atan2(tv[1], tv[0]) - line) if np.any(tv) else 180.0
    # Straightness: distance from the line the formation actually draws, Head to Tail.
    length = math.hypot(tv[0], tv[1])
    w = tv / length if length > 0 else u
    deviation = float(np.abs(rel @ np.array([-w[1], w[0]]))[others].max(initial=0.0))
    order = np.sort(along)
    gaps = np.diff(order)
    mean = float(gaps.mean()) if len(gaps) else 0.0
    cv = float(gaps.std() / mean) if len(gaps) > 1 and mean > 0 else (0.0 if len(gaps) else 1.0)
    orient = max((_angle_deg(float(h) - float(heading[head])) for h in heading), default=0.0)
    return FormationMetrics(
        head_facing_deg=facing,
        line_deviation=deviation,
        line_angle_deg=line_angle,
        spacing_cv=cv,
        min_gap=float(gaps.min(initial=math.inf)) if len(gaps) else 0.0,
        max_gap=float(gaps.max(initial=0.0)),
        orientation_deg=orient,
        tail_at_end=bool(along[tail] >= along[others].max(initial=-math.inf) - 1e-9)
        and bool(np.all(along[others] > 0.0)),
        ideal_deviation=ideal,
    )


#: 180 / pi as math.degrees multiplies by it.
_DEG = 180.0 / math.pi


def formation_ok(
    pos: np.ndarray,
    heading: np.ndarray,
    head: int,
    tail: int,
    goal: tuple[float, float],
    angle_deg: float,
    t: Thresholds,
) -> bool:
    """formation_metrics(...).ok(t), criterion by criterion, cheapest first, stopping at the
    first one that fails: a judge asks this every tick, and most ticks of a run fail one of
    the first. Every criterion is computed by the same expressions as formation_metrics,
    so the answer is the same bit for bit."""
    hp = pos[head]
    to_goal = np.asarray(goal, dtype=np.float64) - hp
    g = math.atan2(to_goal[1], to_goal[0])
    if not _angle_deg(float(heading[head]) - g) <= t.head_facing_deg:
        return False
    line = g + math.radians(angle_deg)
    tv = pos[tail] - hp
    moved = tv[0] != 0.0 or tv[1] != 0.0
    line_angle = _angle_deg(math.atan2(tv[1], tv[0]) - line) if moved else 180.0
    if not line_angle <= t.line_angle_deg:
        return False
    u = np.array([math.cos(line), math.sin(line)])
    rel = pos - hp
    along = rel @ u
    others = np.arange(len(pos)) != head
    tail_at_end = bool(along[tail] >= along[others].max(initial=-math.inf) - 1e-9) and bool(
        np.all(along[others] > 0.0)
    )
    if not tail_at_end:
        return False
    length = math.hypot(tv[0], tv[1])
    w = tv / length if length > 0 else u
    deviation = float(np.abs(rel @ np.array([-w[1], w[0]]))[others].max(initial=0.0))
    if not deviation <= t.line_deviation:
        return False
    gaps = np.diff(np.sort(along))
    min_gap = float(gaps.min(initial=math.inf)) if len(gaps) else 0.0
    if not min_gap >= t.min_gap:
        return False
    # gaps.mean() and gaps.std() as numpy computes them, without their wrappers.
    if not _spacing_cv(gaps) <= t.spacing_cv:
        return False
    return _orientation_within(heading, head, t.orientation_deg)


def _angles_deg(a: np.ndarray) -> np.ndarray:
    """_angle_deg of each value, the same bits, in a few array operations.
    math.remainder(a, 2 pi) is a itself when |a| <= pi, and a -+ 2 pi when pi < |a| <= 3 pi
    (at 3 pi exactly it is -pi, of the same magnitude); that subtraction is exact (Sterbenz:
    a lies within a factor of two of 2 pi), so each angle is |remainder| * (180 / pi), the
    product math.degrees takes. Any other value (NaN included) is measured by _angle_deg
    itself."""
    mag = np.abs(a)
    out = np.where(mag <= math.pi, mag, np.abs(mag - 2.0 * math.pi)) * _DEG
    odd = np.flatnonzero(~(mag <= 3.0 * math.pi))
    for i in odd.tolist():
        out[i] = _angle_deg(float(a[i]))
    return out


def formation_ok_many(
    pos: np.ndarray,
    heading: np.ndarray,
    starts: np.ndarray,
    stops: np.ndarray,
    heads: np.ndarray,
    tails: np.ndarray,
    goals: np.ndarray,
    angle_deg: float,
    t: Thresholds,
) -> np.ndarray:
    """formation_ok of many formations at once, the same answers: formation e is the agents
    starts[e] .. stops[e] - 1 of pos and heading, with its Head heads[e] and Tail tails[e]
    (indices into pos) and its goal goals[e]. A batch's judges ask this once a tick for all
    their episodes. Each quantity is computed by formation_ok's own expressions (math.atan2
    and math.cos of the same floats, each formation's own `rel @ u` and sums), so the
    answers are the same bit for bit; the criteria are evaluated for all the formations
    still in, array-wide where an operation is exact whatever the grouping (differences,
    comparisons, sorting, maxima and minima per formation)."""
    hp = take_rows(pos, heads)
    to_goal = goals - hp
    g = np.array([math.atan2(y, x) for x, y in to_goal.tolist()])
    ok = _angles_deg(heading[heads] - g) <= t.head_facing_deg
    line = g + math.radians(angle_deg)
    tv = take_rows(pos, tails) - hp
    moved = (tv[:, 0] != 0.0) | (tv[:, 1] != 0.0)
    tail_dir = np.array([math.atan2(y, x) for x, y in tv.tolist()])
    ok &= np.where(moved, _angles_deg(tail_dir - line), 180.0) <= t.line_angle_deg
    if ok.any():
        sel = np.flatnonzero(ok)
        ok[sel] = _line_criteria(
            pos,
            heading,
            starts[sel],
            stops[sel],
            heads[sel],
            tails[sel] - starts[sel],
            hp[sel],
            line[sel],
            tv[sel],
            t,
        )
    return ok


def _line_criteria(
    pos: np.ndarray,
    heading: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    heads: np.ndarray,
    tail_at: np.ndarray,
    hp: np.ndarray,
    line: np.ndarray,
    tv: np.ndarray,
    t: Thresholds,
) -> np.ndarray:
    """formation_ok's criteria after the first two, for the formations lo[f] .. hi[f] - 1
    (Head heads[f], Tail tail_at[f] rows after lo[f]; hp, line and tv as formation_ok
    computes them)."""
    sizes = hi - lo
    offset = np.concatenate(([0], np.cumsum(sizes)))
    rows = np.arange(int(offset[-1])) + np.repeat(lo - offset[:-1], sizes)
    form = np.repeat(np.arange(len(lo)), sizes)
    rel = take_rows(pos, rows) - take_rows(hp, form)
    along, across = _projections(rel, offset, line, tv)
    first = offset[:-1]
    others = np.ones(len(rows), dtype=bool)
    others[heads - lo + first] = False
    # The Tail at the far end, every other agent ahead of the Head along the line.
    beyond = np.maximum.reduceat(np.where(others, along, -math.inf), first)
    keep = along[tail_at + first] >= beyond - 1e-9
    keep &= np.add.reduceat((along > 0.0) | ~others, first) == sizes
    # Straightness: the largest distance from the Head-Tail line.
    keep &= np.maximum.reduceat(np.where(others, np.abs(across), 0.0), first) <= t.line_deviation
    # Gaps between neighbours along the line, each formation's sorted on its own.
    order = np.lexsort((along, form))
    ranked, ranked_form = along[order], form[order]
    inner = ranked_form[1:] == ranked_form[:-1]  # gaps within one formation
    gaps = (ranked[1:] - ranked[:-1])[inner]
    min_gap = np.full(len(lo), math.inf)
    np.minimum.at(min_gap, ranked_form[1:][inner], gaps)
    keep &= np.where(sizes > 1, min_gap, 0.0) >= t.min_gap
    # Orientation: every agent's heading against the Head's.
    turned = _angles_deg(heading[rows] - take_rows(heading[heads], form))
    keep &= np.maximum.reduceat(turned, first) <= t.orientation_deg
    gap_start = np.concatenate(([0], np.cumsum(sizes - 1)))
    for f in np.flatnonzero(keep).tolist():
        keep[f] = _spacing_cv(gaps[int(gap_start[f]) : int(gap_start[f + 1])]) <= t.spacing_cv
    return keep


def _projections(
    rel: np.ndarray, offset: np.ndarray, line: np.ndarray, tv: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Per row of each formation f (rows offset[f] .. offset[f + 1] - 1 of rel): its offset
    from the Head along the formation's line, `rel @ u`, and across the Head-Tail line,
    `rel @ (-w1, w0)`, as formation_ok takes them. The formations of one size are one
    stacked matmul, whose every (agents, 2) @ (2, 1) slice numpy computes as the (agents, 2)
    @ (2,) product formation_ok asks for (tests/test_performance_paths.py)."""
    cos = np.array([math.cos(v) for v in line.tolist()])
    sin = np.array([math.sin(v) for v in line.tolist()])
    length = np.array([math.hypot(x, y) for x, y in tv.tolist()])
    u = np.column_stack((cos, sin))
    w = np.where((length > 0)[:, None], tv / np.where(length > 0, length, 1.0)[:, None], u)
    normal = np.column_stack((-w[:, 1], w[:, 0]))
    along, across = np.empty(len(rel)), np.empty(len(rel))
    sizes = np.diff(offset)
    for size in np.unique(sizes).tolist():
        forms = np.flatnonzero(sizes == size)
        at = (offset[forms][:, None] + np.arange(size)).ravel()
        block = take_rows(rel, at).reshape(len(forms), size, 2)
        along[at] = (block @ u[forms][:, :, None]).ravel()
        across[at] = (block @ normal[forms][:, :, None]).ravel()
    return along, across


def _spacing_cv(gaps: np.ndarray) -> float:
    """formation_ok's spacing: the sum over the count, the root of the summed squared
    deviations over the count, over the mean."""
    k = len(gaps)
    mean = float(np.add.reduce(gaps)) / k if k else 0.0
    if k > 1 and mean > 0:
        dev = gaps - mean
        return math.sqrt(float(np.add.reduce(dev * dev)) / k) / mean
    return 0.0 if k else 1.0


def _orientation_within(heading: np.ndarray, head: int, limit: float) -> bool:
    """max(_angle_deg(h - heading[head]) for h in heading) <= limit, as formation_metrics
    computes it, by _angles_deg (the same angles); with a NaN among them, by that very max
    over them in order, as the loop would take it."""
    angles = _angles_deg(heading - float(heading[head]))
    if np.isnan(angles).any():
        return max(angles.tolist()) <= limit
    return bool(np.all(angles <= limit))
