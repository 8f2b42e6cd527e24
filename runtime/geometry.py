"""The geometry and sensing the vectorised primitives share: vector lengths and directions,
bearings, points on segments and lines, and what each agent senses ahead."""

from __future__ import annotations

import numpy as np

from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import World, box_distance, row_dot, take_rows, wrap_angle

#: Lengths of the last few large vector arrays (see norm): (vectors, lengths), newest last.
_NORM_MEMO: list[tuple[np.ndarray, np.ndarray]] = []
_NORM_MEMO_SIZE = 4
#: Smaller arrays are not worth remembering.
_NORM_MEMO_MIN = 1000


def norm(v: np.ndarray) -> np.ndarray:
    """Length of each row vector. np.hypot is slow here (13 ns an element) and features of
    one transition often measure the same vectors (Between and DirectionSimilarity of the
    same two targets both take their offsets from the agent), so the lengths of the last few
    large inputs are remembered by content. Read-only: the result may be shared."""
    if len(v) < _NORM_MEMO_MIN:
        return np.hypot(v[:, 0], v[:, 1])
    for seen, length in _NORM_MEMO:
        if (
            seen.shape == v.shape
            and seen.dtype == v.dtype
            and seen[0, 0] == v[0, 0]
            and seen[-1, 1] == v[-1, 1]
            and np.array_equal(seen, v)
        ):
            return length
    length = np.hypot(v[:, 0], v[:, 1])
    length.flags.writeable = False
    _NORM_MEMO.append((v.copy(), length))
    del _NORM_MEMO[:-_NORM_MEMO_SIZE]
    return length


def nonzero(v: np.ndarray) -> np.ndarray:
    """Exactly norm(v) > 0.0 for every input (an infinite part gives True, else a NaN part
    False), without np.hypot, which is slow here (13 ns an element; this is a fifth)."""
    x, y = v[:, 0], v[:, 1]
    return (((x != 0.0) | (y != 0.0)) & ~(np.isnan(x) | np.isnan(y))) | np.isinf(x) | np.isinf(y)


def direction(v: np.ndarray) -> np.ndarray:
    """World angle of each vector in radians; 0 for a zero vector."""
    return np.arctan2(v[:, 1], v[:, 0])


def all_valid(*targets: Resolved) -> np.ndarray:
    valid = targets[0].valid.copy()
    for t in targets[1:]:
        valid &= t.valid
    return valid


def bearing_of(v: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Angle of v relative to the heading, in (-pi, pi]; 0 for a zero vector."""
    return np.where(nonzero(v), wrap_angle(direction(v) - heading), 0.0)


def line_goal(
    reach: np.ndarray, a: np.ndarray, b: np.ndarray, clearance: float
) -> tuple[np.ndarray, np.ndarray]:
    """MoveToLine's goal on segment ab: the point `reach` from b along the segment, at least
    `clearance` from both ends. `reach` is remembered when the behavior starts (see
    line_reach), so the place stays fixed while the segment's far end moves."""
    ab = b - a
    length2 = row_dot(ab, ab)
    safe = np.sqrt(np.where(length2 > 0.0, length2, 1.0))
    lo = np.minimum(clearance / safe, 0.5)
    t = np.where(length2 > 0.0, np.clip(1.0 - reach / safe, lo, 1.0 - lo), 0.0)
    return a + t[:, None] * ab, t


def line_reach(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where MoveToLine aims, as a distance from b along b -> a: the agent's projection on
    the line, mirrored when it lies beyond b (an agent ahead of the Head takes a place as far
    behind it, rather than all such agents meeting at b's end); 0 when a == b."""
    ba = a - b
    length = norm(ba)
    along = row_dot(p - b, ba) / np.where(length > 0.0, length, 1.0)
    return np.where(length > 0.0, np.abs(along), 0.0)


def on_segment(
    q: np.ndarray, a: np.ndarray, b: np.ndarray, clearance: float
) -> tuple[np.ndarray, np.ndarray]:
    """The point of segment ab nearest to q, at least `clearance` from both ends (the
    middle when the segment is shorter than twice that); a when a == b."""
    ab = b - a
    length2 = row_dot(ab, ab)
    safe = np.where(length2 > 0.0, length2, 1.0)
    lo = np.minimum(clearance / np.sqrt(safe), 0.5)
    t = np.where(length2 > 0.0, np.clip(row_dot(q - a, ab) / safe, lo, 1.0 - lo), 0.0)
    return a + t[:, None] * ab, t


def sense_ahead(
    world: World, idx: np.ndarray, toward: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The nearest thing in each agent's sensing cone: (distance, bearing in radians, agent
    index, or -1 for an obstacle circle or nothing); distance is inf when nothing is sensed.
    Only the nearest other agent is considered (one shared k-d tree query per tick), at
    centre distance; obstacle circles at surface distance, when their angular extent
    overlaps the cone."""
    # Steering senses around the direction it wants to go (`toward`), not the heading, so
    # that turning does not change what it avoids (which made blocked agents chatter).
    p = take_rows(world.pos, idx)
    h = world.heading[idx] if toward is None else toward
    reach, cone = world.params.sense_range, world.params.sense_cone
    nn, nd = world.nearest_neighbour()
    j, d = nn[idx], nd[idx]
    bearing = bearing_of(take_rows(world.pos, np.maximum(j, 0)) - p, h)
    seen = (j >= 0) & (d <= reach) & (np.abs(bearing) <= cone)
    dist = np.where(seen, d, np.inf)
    bearing = np.where(seen, bearing, 0.0)
    who = np.where(seen, j, -1)
    if len(world.obstacles):
        dist, bearing, who = _sense_obstacles(world, p, h, dist, bearing, who)
    if len(world.boxes):
        dist, bearing, who = _sense_boxes(world, p, h, dist, bearing, who)
    return dist, bearing, who


def _sense_boxes(
    world: World,
    p: np.ndarray,
    h: np.ndarray,
    dist: np.ndarray,
    bearing: np.ndarray,
    who: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Boxes at surface distance, when the nearest point of the box is in the cone."""
    reach, cone = world.params.sense_range, world.params.sense_cone
    surface, near = box_distance(p, world.boxes)
    v = near - p[:, None, :]
    b = wrap_angle(np.arctan2(v[..., 1], v[..., 0]) - h[:, None])
    seen = (surface <= reach) & (np.abs(b) <= cone)
    return _keep_nearer(surface, seen, b, dist, bearing, who)


def _sense_obstacles(
    world: World,
    p: np.ndarray,
    h: np.ndarray,
    dist: np.ndarray,
    bearing: np.ndarray,
    who: np.ndarray,
) -> tuple[np.ndarray, ...]:
    reach, cone = world.params.sense_range, world.params.sense_cone
    centre, r = world.obstacles[None, :, :2], world.obstacles[None, :, 2]
    v = centre - p[:, None, :]
    dc = np.hypot(v[..., 0], v[..., 1])
    surface = dc - r
    half_width = np.where(
        dc > 0.0, np.arcsin(np.clip(r / np.where(dc > 0.0, dc, 1.0), 0, 1)), np.pi / 2.0
    )
    b = wrap_angle(np.arctan2(v[..., 1], v[..., 0]) - h[:, None])
    seen = (surface <= reach) & (np.abs(b) <= cone + half_width)
    return _keep_nearer(surface, seen, b, dist, bearing, who)


def _keep_nearer(
    surface: np.ndarray,
    seen: np.ndarray,
    b: np.ndarray,
    dist: np.ndarray,
    bearing: np.ndarray,
    who: np.ndarray,
) -> tuple[np.ndarray, ...]:
    """Per agent (row), the nearest seen obstacle (column) where it is nearer than what was
    sensed so far: its surface distance and bearing, and -1 (an obstacle) for who."""
    surface = np.where(seen, surface, np.inf)
    m = np.argmin(surface, axis=1)
    rows = np.arange(len(surface))
    nearer = surface[rows, m] < dist
    return (
        np.where(nearer, surface[rows, m], dist),
        np.where(nearer, b[rows, m], bearing),
        np.where(nearer, -1, who),
    )
