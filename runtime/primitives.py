"""Vectorised implementations of every feature and atomic behavior in the primitive
catalogue, and the registry through which a user module adds its own primitives."""

from __future__ import annotations

import importlib
import importlib.util
import sys
from collections.abc import Callable, Sequence

import numpy as np

from hitabc.core.catalog import BUILTIN_PRIMITIVES, Catalog, PrimitiveKind, PrimitiveSpec
from hitabc.core.errors import HitabError, RunError
from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import CONTACT, World, box_distance, row_dot, take_rows, wrap_angle

#: f(world, idx, *targets) -> (k,) float64
Feature = Callable[..., np.ndarray]
#: a(world, idx, entered, *targets) -> (speed (k,), turn (k,))
Action = Callable[..., tuple[np.ndarray, ...]]

FEATURES: dict[str, Feature] = {}
ACTIONS: dict[str, Action] = {}

#: Specs of primitives registered at run time, by name, in registration order.
USER_SPECS: dict[str, PrimitiveSpec] = {}
_SPECS_BY_MODULE: dict[str, list[PrimitiveSpec]] = {}

#: The built-in primitives (a user module cannot replace them): their features only read
#: their targets, so the engine may hand the same resolved target to several of them.
BUILTIN_NAMES = frozenset(p.name for p in BUILTIN_PRIMITIVES)


def _builtin_feature(fn: Feature) -> Feature:
    FEATURES[fn.__name__] = fn
    return fn


def _builtin_action(fn: Action) -> Action:
    ACTIONS[fn.__name__] = fn
    return fn


# -- shared geometry ----------------------------------------------------------------------


#: Lengths of the last few large vector arrays (see _norm): (vectors, lengths), newest last.
_NORM_MEMO: list[tuple[np.ndarray, np.ndarray]] = []
_NORM_MEMO_SIZE = 4
#: Smaller arrays are not worth remembering.
_NORM_MEMO_MIN = 1000


def _norm(v: np.ndarray) -> np.ndarray:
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


def _nonzero(v: np.ndarray) -> np.ndarray:
    """Exactly _norm(v) > 0.0 for every input (an infinite part gives True, else a NaN part
    False), without np.hypot, which is slow here (13 ns an element; this is a fifth)."""
    x, y = v[:, 0], v[:, 1]
    return (((x != 0.0) | (y != 0.0)) & ~(np.isnan(x) | np.isnan(y))) | np.isinf(x) | np.isinf(y)


def _direction(v: np.ndarray) -> np.ndarray:
    """World angle of each vector in radians; 0 for a zero vector."""
    return np.arctan2(v[:, 1], v[:, 0])


def _all_valid(*targets: Resolved) -> np.ndarray:
    valid = targets[0].valid.copy()
    for t in targets[1:]:
        valid &= t.valid
    return valid


def _bearing_of(v: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """Angle of v relative to the heading, in (-pi, pi]; 0 for a zero vector."""
    return np.where(_nonzero(v), wrap_angle(_direction(v) - heading), 0.0)


def _line_goal(
    reach: np.ndarray, a: np.ndarray, b: np.ndarray, clearance: float
) -> tuple[np.ndarray, np.ndarray]:
    """MoveToLine's goal on segment ab: the point `reach` from b along the segment, at least
    `clearance` from both ends. `reach` is remembered when the behavior starts (see
    _line_reach), so the place stays fixed while the segment's far end moves."""
    ab = b - a
    length2 = row_dot(ab, ab)
    safe = np.sqrt(np.where(length2 > 0.0, length2, 1.0))
    lo = np.minimum(clearance / safe, 0.5)
    t = np.where(length2 > 0.0, np.clip(1.0 - reach / safe, lo, 1.0 - lo), 0.0)
    return a + t[:, None] * ab, t


def _line_reach(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Where MoveToLine aims, as a distance from b along b -> a: the agent's projection on
    the line, mirrored when it lies beyond b (an agent ahead of the Head takes a place as far
    behind it, rather than all such agents meeting at b's end); 0 when a == b."""
    ba = a - b
    length = _norm(ba)
    along = row_dot(p - b, ba) / np.where(length > 0.0, length, 1.0)
    return np.where(length > 0.0, np.abs(along), 0.0)


def _on_segment(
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
    bearing = _bearing_of(take_rows(world.pos, np.maximum(j, 0)) - p, h)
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
    surface = np.where(seen, surface, np.inf)
    m = np.argmin(surface, axis=1)
    rows = np.arange(len(p))
    nearer = surface[rows, m] < dist
    return (
        np.where(nearer, surface[rows, m], dist),
        np.where(nearer, b[rows, m], bearing),
        np.where(nearer, -1, who),
    )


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
    surface = np.where(seen, surface, np.inf)
    m = np.argmin(surface, axis=1)
    rows = np.arange(len(p))
    nearer = surface[rows, m] < dist
    return (
        np.where(nearer, surface[rows, m], dist),
        np.where(nearer, b[rows, m], bearing),
        np.where(nearer, -1, who),
    )


# -- features -----------------------------------------------------------------------------
# Every feature reads 0.0 when any of its targets is missing (Resolved.valid False).


@_builtin_feature
def DistanceTo(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    return np.where(x.valid, _norm(x.pos - take_rows(world.pos, idx)), 0.0)


@_builtin_feature
def AngleTo(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    angle = _bearing_of(x.pos - take_rows(world.pos, idx), world.heading[idx])
    return np.where(x.valid, np.degrees(angle), 0.0)


@_builtin_feature
def HeadingDiff(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    return np.where(x.valid, np.degrees(wrap_angle(x.heading - world.heading[idx])), 0.0)


@_builtin_feature
def DirectionSimilarity(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    p = take_rows(world.pos, idx)
    va, vb = a.pos - p, b.pos - p
    scale = _norm(va) * _norm(vb)
    cos = row_dot(va, vb) / np.where(scale > 0.0, scale, 1.0)
    return np.where(_all_valid(a, b) & (scale > 0.0), np.clip(cos, -1.0, 1.0), 0.0)


@_builtin_feature
def DirectionAngle(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    """DirectionSimilarity's angle with its side: signed, from agent->A to agent->B."""
    p = take_rows(world.pos, idx)
    u, v = a.pos - p, b.pos - p
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    defined = _nonzero(u) & _nonzero(v)
    angle = np.degrees(np.arctan2(cross, row_dot(u, v)))
    angle = np.where(angle <= -180.0, 180.0, angle)  # the range is (-180, 180]
    return np.where(_all_valid(a, b) & defined, angle, 0.0)


@_builtin_feature
def Between(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    # The same agent or point gives da == db exactly, hence 0, without a special case.
    p = take_rows(world.pos, idx)
    da, db = _norm(a.pos - p), _norm(b.pos - p)
    total = da + db
    value = (da - db) / np.where(total > 0.0, total, 1.0)
    return np.where(_all_valid(a, b), value, 0.0)


@_builtin_feature
def DistanceBetween(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    p = take_rows(world.pos, idx)
    nearest, _ = _on_segment(p, a.pos, b.pos, 0.0)
    return np.where(_all_valid(a, b), _norm(p - nearest), 0.0)


@_builtin_feature
def RelativeDirection(
    world: World, idx: np.ndarray, a: Resolved, b: Resolved, c: Resolved
) -> np.ndarray:
    # atan2(u x v, u . v) stays accurate near 0 and 180 degrees, unlike acos of a cosine.
    u, v = b.pos - a.pos, c.pos - a.pos
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = row_dot(u, v)
    # A zero vector has no direction; without the guard atan2 would read the sign of a 0.0.
    defined = _nonzero(u) & _nonzero(v)
    angle = np.degrees(np.arctan2(cross, dot))
    angle = np.where(angle <= -180.0, 180.0, angle)  # the range is (-180, 180]
    return np.where(_all_valid(a, b, c) & defined, angle, 0.0)


@_builtin_feature
def Obstacle(world: World, idx: np.ndarray) -> np.ndarray:
    dist, _, _ = sense_ahead(world, idx)
    return np.isfinite(dist).astype(np.float64)


@_builtin_feature
def Speed(world: World, idx: np.ndarray) -> np.ndarray:
    if world.prev_pos is None:
        return np.zeros(len(idx))
    d = take_rows(world.pos, idx) - take_rows(world.prev_pos, idx)
    return np.hypot(d[:, 0], d[:, 1])


# -- steering helpers ---------------------------------------------------------------------


def _steer(
    world: World, idx: np.ndarray, desired: np.ndarray, speed: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Turn toward the desired direction (at most the turn rate) and move at `speed` only
    while the heading is within the facing tolerance of it; otherwise turn in place."""
    p = world.params
    error = wrap_angle(desired - world.heading[idx])
    # Facing exactly away, either way round is right; turn left, in both implementations.
    error = np.where(np.abs(error) > np.pi - 1e-9, np.pi, error)
    facing = np.abs(error) < p.facing_tolerance
    speed = np.broadcast_to(np.asarray(speed, dtype=np.float64), error.shape)
    return np.where(facing, speed, 0.0), np.clip(error, -p.turn_rate, p.turn_rate)


def _straight(
    world: World, idx: np.ndarray, desired: np.ndarray, speed: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Move exactly along the desired direction, forward or backing up, whichever end of
    the agent is nearer to facing it: turn that end toward it, and move only once the turn
    of this tick brings it exactly onto it (the turn comes before the move), so the path
    stays on the line and never drifts sideways."""
    tr = world.params.turn_rate
    error = wrap_angle(desired - world.heading[idx])
    back = np.abs(error) > np.pi / 2.0
    end_error = np.where(back, wrap_angle(error + np.pi), error)
    speed = np.broadcast_to(np.asarray(speed, dtype=np.float64), error.shape)
    moving = np.where(np.abs(end_error) <= tr, np.where(back, -speed, speed), 0.0)
    return moving, np.clip(end_error, -tr, tr)


def _turn_only(world: World, error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tr = world.params.turn_rate
    return np.zeros(len(error)), np.clip(error, -tr, tr)


def _avoid(
    world: World,
    idx: np.ndarray,
    desired: np.ndarray,
    goal_dist: np.ndarray | float,
    ignore: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """Deflect the desired direction away from the nearest thing sensed ahead, when it is
    nearer than the goal and is not one of the agents in `ignore` (the goals themselves).
    The deflection grows linearly from 0 at sense_range to avoid_gain at contact."""
    dist, bearing, who = sense_ahead(world, idx, desired)
    p = world.params
    act = np.isfinite(dist) & (dist < goal_dist)
    for agents in ignore:
        act &= ~((who >= 0) & (who == agents))
    strength = np.clip(1.0 - dist / p.sense_range, 0.0, 1.0)
    side = np.where(bearing > 0.0, -1.0, 1.0)
    return _slide(world, idx, np.where(act, desired + side * p.avoid_gain * strength, desired))


def _slide(world: World, idx: np.ndarray, desired: np.ndarray) -> np.ndarray:
    """In contact with its nearest agent, drop the part of the direction that presses on it,
    so a blocked agent slides around instead of pushing against the collision resolver."""
    nn, nd = world.nearest_neighbour()
    j, d = nn[idx], nd[idx]
    touching = (j >= 0) & (d < CONTACT * world.params.radius) & (d > 0.0)
    if not np.any(touching):
        return desired
    rows = np.flatnonzero(touching)
    n = (take_rows(world.pos, j[rows]) - take_rows(world.pos, idx[rows])) / d[rows, None]
    u = np.column_stack((np.cos(desired[rows]), np.sin(desired[rows])))
    press = row_dot(u, n)
    t = u - press[:, None] * n
    flat = np.hypot(t[:, 0], t[:, 1]) < 1e-9
    slid = np.where(flat, desired[rows] + np.pi / 2.0, np.arctan2(t[:, 1], t[:, 0]))
    out = desired.copy()
    out[rows] = np.where(press > 0.0, slid, desired[rows])
    return out


def _stop_unless(
    ok: np.ndarray, speed: np.ndarray, turn: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    return np.where(ok, speed, 0.0), np.where(ok, turn, 0.0)


def _go_to(
    world: World,
    idx: np.ndarray,
    goal: np.ndarray,
    goal_agent: np.ndarray,
    ok: np.ndarray,
    ignore: Sequence[np.ndarray],
    avoid: bool = True,
    tolerance: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Steer to a goal point with avoidance; stop within `radius` of it. When the goal is an
    agent's body (goal_agent >= 0), stop at 3 * radius instead: bodies cannot overlap, and
    pressing on would only jitter against the collision resolver. `tolerance` replaces the
    world's arrive_tolerance for a point."""
    p = world.params
    v = goal - take_rows(world.pos, idx)
    d = _norm(v)
    body = goal_agent >= 0
    touch = np.where(body, 2.0 * p.radius, 0.0)
    arrive = np.where(body, 3.0 * p.radius, p.arrive_tolerance if tolerance is None else tolerance)
    limit = np.minimum(p.speed, np.maximum(d - touch, 0.0))
    if avoid:
        speed, turn = _steer(world, idx, _avoid(world, idx, _direction(v), d, ignore), limit)
    else:
        speed, turn = _straight(world, idx, _direction(v), limit)
    return _stop_unless(ok & (d > arrive), speed, turn)


def _orbit(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, sense: float
) -> tuple[np.ndarray, np.ndarray]:
    """Circle x (sense +1 counter-clockwise, -1 clockwise) at the radius recorded on entry,
    at full speed or orbit_step round x a tick, whichever is slower. The heading aims at
    the chord that lands back on the circle after one step, corrected toward the radius by
    atan(error / (2 * speed)) (full speed: a slow step still slides round an agent in the
    way)."""
    p = world.params
    out = take_rows(world.pos, idx) - x.pos
    d = _norm(out)
    world.memory[idx[entered]] = d[entered]
    radius = world.memory[idx]
    step = np.minimum(p.speed, radius * p.orbit_step)
    chord = np.arcsin(np.clip(step / np.where(radius > 0.0, 2.0 * radius, 1.0), 0.0, 1.0))
    correction = np.arctan((d - radius) / (2.0 * p.speed))
    desired = _direction(out) + sense * (np.pi / 2.0 + chord + correction)
    desired = _avoid(world, idx, desired, np.inf, (x.index,))
    speed, turn = _steer(world, idx, desired, step)
    return _stop_unless(x.valid & (radius > 1e-9) & (d > 0.0), speed, turn)


# -- atomic behaviors ---------------------------------------------------------------------
# An action whose target is missing stops (speed 0, turn 0); Associate then clears.


@_builtin_action
def Forward(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.full(len(idx), world.params.speed), np.zeros(len(idx))


@_builtin_action
def Backward(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.full(len(idx), -0.5 * world.params.speed), np.zeros(len(idx))


@_builtin_action
def RotateLeft(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.full(len(idx), world.params.turn_rate)


@_builtin_action
def RotateRight(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.full(len(idx), -world.params.turn_rate)


@_builtin_action
def Stop(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.zeros(len(idx))


@_builtin_action
def TurnToward(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    speed, turn = _turn_only(
        world, _bearing_of(x.pos - take_rows(world.pos, idx), world.heading[idx])
    )
    return _stop_unless(x.valid, speed, turn)


@_builtin_action
def TurnAway(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    v = take_rows(world.pos, idx) - x.pos
    speed, turn = _turn_only(world, _bearing_of(v, world.heading[idx]))
    return _stop_unless(x.valid, speed, turn)


@_builtin_action
def AlignWith(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    speed, turn = _turn_only(world, wrap_angle(x.heading - world.heading[idx]))
    return _stop_unless(x.valid, speed, turn)


@_builtin_action
def MoveToward(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return _go_to(world, idx, x.pos, x.index, x.valid, (x.index,))


@_builtin_action
def Approach(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # Straight at X, like MoveAway the other way: the line an agent keeps to stays straight.
    return _go_to(world, idx, x.pos, x.index, x.valid, (x.index,), avoid=False)


def _away(
    world: World, idx: np.ndarray, x: Resolved, speed: float, avoid: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    v = take_rows(world.pos, idx) - x.pos
    # Standing on X there is no "away": keep the current heading.
    desired = np.where(_nonzero(v), _direction(v), world.heading[idx])
    if not avoid:
        return _stop_unless(x.valid, *_straight(world, idx, desired, speed))
    desired = _avoid(world, idx, desired, np.inf, (x.index,))
    return _stop_unless(x.valid, *_steer(world, idx, desired, speed))


@_builtin_action
def MoveAway(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return _away(world, idx, x, world.params.speed)


@_builtin_action
def Retreat(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # Straight away, like Approach toward: the line an endpoint draws stays straight.
    return _away(world, idx, x, world.params.speed, avoid=False)


@_builtin_action
def Orbit(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return _orbit(world, idx, entered, x, -1.0)


@_builtin_action
def OrbitNeg(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return _orbit(world, idx, entered, x, 1.0)


@_builtin_action
def MoveToLine(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, y: Resolved
) -> tuple[np.ndarray, ...]:
    if np.any(entered):  # the place is chosen on entry only
        rows = np.flatnonzero(entered)
        world.memory[idx[rows]] = _line_reach(
            take_rows(world.pos, idx[rows]), x.pos[rows], y.pos[rows]
        )
    goal, t = _line_goal(world.memory[idx], x.pos, y.pos, world.params.line_clearance)
    at_body = np.where(t <= 0.0, x.index, -1)
    # The goal keeps clear of the endpoints, so they are obstacles like any other agent.
    return _go_to(world, idx, goal, at_body, _all_valid(x, y), ())


@_builtin_action
def MoveToMidpoint(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, y: Resolved
) -> tuple[np.ndarray, ...]:
    at_body = np.where(x.index == y.index, x.index, -1)
    return _settle(world, idx, 0.5 * (x.pos + y.pos), at_body, _all_valid(x, y), (x.index, y.index))


@_builtin_action
def MoveToMidpointOn(
    world: World,
    idx: np.ndarray,
    entered: np.ndarray,
    x: Resolved,
    y: Resolved,
    a: Resolved,
    b: Resolved,
) -> tuple[np.ndarray, ...]:
    # The midpoint of X and Y, brought onto the segment AB (clear of its ends).
    lo = world.params.line_clearance
    goal, _ = _on_segment(0.5 * (x.pos + y.pos), a.pos, b.pos, lo)
    ok = _all_valid(x, y, a, b)
    return _settle(world, idx, goal, np.full(len(idx), -1), ok, (x.index, y.index))


def _settle(
    world: World,
    idx: np.ndarray,
    goal: np.ndarray,
    at_body: np.ndarray,
    ok: np.ndarray,
    ignore: Sequence[np.ndarray],
) -> tuple[np.ndarray, np.ndarray]:
    """Go to a nearby point and stop finely there (midpoint_tolerance); a point just behind
    is reached by backing up along the heading instead of turning round."""
    p = world.params
    speed, turn = _go_to(world, idx, goal, at_body, ok, ignore, tolerance=p.midpoint_tolerance)
    v = goal - take_rows(world.pos, idx)
    d = _norm(v)
    h = world.heading[idx]
    cos, sin = np.cos(h), np.sin(h)
    behind = -(v[:, 0] * cos + v[:, 1] * sin)
    # Only a point in the rear cone (the facing tolerance, behind): backing straight never
    # closes a sideways offset, and a point abeam would be backed toward for ever.
    aside = np.abs(v[:, 1] * cos - v[:, 0] * sin)
    rear = (behind > 0.0) & (aside < behind * np.tan(p.facing_tolerance))
    back = ok & (at_body < 0) & (d > p.midpoint_tolerance) & (d <= p.shuffle_reach) & rear
    if np.any(back):
        speed = np.where(back, -np.minimum(p.speed, behind), speed)
        turn = np.where(back, 0.0, turn)
    return speed, turn


@_builtin_action
def Associate(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # An agent is remembered by index (it is followed); anything else as a fixed point.
    world.assoc_valid[idx] = x.valid
    world.assoc_agent[idx] = np.where(x.valid, x.index, -1)
    world.assoc_point[idx] = x.pos
    return np.zeros(len(idx)), np.zeros(len(idx))


# -- user primitives ----------------------------------------------------------------------


def _register(spec: PrimitiveSpec, fn: Callable[..., object]) -> PrimitiveSpec:
    if not spec.name.isidentifier():
        raise RunError(f"primitive name {spec.name!r} is not an identifier")
    if spec.name in BUILTIN_NAMES or spec.name in USER_SPECS:
        raise RunError(f"primitive {spec.name!r} is already defined")
    if not callable(fn):
        raise RunError(f"primitive {spec.name!r}: implementation is not callable")
    USER_SPECS[spec.name] = spec
    _SPECS_BY_MODULE.setdefault(getattr(fn, "__module__", None) or "", []).append(spec)
    return spec


def register_feature(
    name: str, params: Sequence[str], fn: Feature, doc: str = "", units: str = ""
) -> PrimitiveSpec:
    """Add a feature `fn(world, idx, *targets) -> (k,) float64`; returns its spec."""
    spec = _register(PrimitiveSpec(name, PrimitiveKind.FEATURE, tuple(params), doc, units), fn)
    FEATURES[name] = fn
    return spec


def register_action(name: str, params: Sequence[str], fn: Action, doc: str = "") -> PrimitiveSpec:
    """Add an atomic behavior `fn(world, idx, entered, *targets) -> (speed, turn)`."""
    spec = _register(PrimitiveSpec(name, PrimitiveKind.ATOMIC, tuple(params), doc), fn)
    ACTIONS[name] = fn
    return spec


def unregister(name: str) -> None:
    """Remove a user primitive (tests, interactive sessions); built-ins cannot be removed."""
    if name not in USER_SPECS:
        raise RunError(f"{name!r} is not a user primitive")
    del USER_SPECS[name]
    FEATURES.pop(name, None)
    ACTIONS.pop(name, None)
    for specs in _SPECS_BY_MODULE.values():
        specs[:] = [s for s in specs if s.name != name]


def load_user_module(module_name: str) -> list[PrimitiveSpec]:
    """Import the module the user named (the only dynamic import in hitabc) and return the
    specs it registers, to extend a validator Catalog with `Catalog.add`."""
    before = set(USER_SPECS)
    # A path to a .py file is loaded as the module hitabc_primitives_<its stem>.
    is_file = module_name.endswith(".py")
    name = "hitabc_primitives_" + module_name.replace("\\", "/").rsplit("/", 1)[-1][:-3]
    name = name if is_file else module_name
    try:
        if is_file:
            spec = importlib.util.spec_from_file_location(name, module_name)
            if spec is None or spec.loader is None:
                raise OSError("not a Python file")
            module = importlib.util.module_from_spec(spec)
            sys.modules[name] = module
            spec.loader.exec_module(module)
        else:
            importlib.import_module(module_name)
    except HitabError:
        raise
    except Exception as e:
        raise RunError(f"cannot load primitives module {module_name!r}: {e}") from e
    mine = {s.name for s in _SPECS_BY_MODULE.get(name, [])}
    return [s for n, s in USER_SPECS.items() if n not in before or n in mine]


def catalog_with_user_primitives() -> Catalog:
    """The built-in catalogue plus every primitive registered so far."""
    catalog = Catalog.builtin()
    for spec in USER_SPECS.values():
        catalog.add(spec)
    return catalog


def unimplemented() -> tuple[list[str], list[str]]:
    """(catalogue entries without an implementation, implementations without an entry)."""
    specs = {p.name: p.kind for p in BUILTIN_PRIMITIVES} | {
        n: s.kind for n, s in USER_SPECS.items()
    }
    impls = {n: PrimitiveKind.FEATURE for n in FEATURES} | {
        n: PrimitiveKind.ATOMIC for n in ACTIONS
    }
    missing = sorted(n for n, k in specs.items() if impls.get(n) is not k)
    extra = sorted(n for n, k in impls.items() if specs.get(n) is not k)
    return missing, extra
