"""How the atomic behaviors move an agent: steering toward a direction, avoiding what is
sensed ahead, sliding along a body in contact, going to a point, orbiting, backing away and
settling on a point. Each returns (speed (k,), turn (k,)) for the selected agents."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hitabc.runtime.geometry import direction, nonzero, norm, sense_ahead
from hitabc.runtime.jit import KERNEL_MIN_AGENTS
from hitabc.runtime.steering_kernels import avoid_rows, libm_agrees, steer_rows
from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import CONTACT, World, row_dot, take_rows, wrap_angle


def _compiled(world: World) -> bool:
    """Whether steering runs its compiled forms (runtime/steering_kernels.py): in worlds of
    KERNEL_MIN_AGENTS or more, without obstacle circles or boxes, where the compiled
    trigonometry gives numpy's bits (libm_agrees)."""
    return (
        world.n >= KERNEL_MIN_AGENTS
        and not len(world.obstacles)
        and not len(world.boxes)
        and libm_agrees()
    )


def _per_agent(x: np.ndarray | float, k: int) -> np.ndarray:
    """x as k contiguous floats (a scalar repeated), as the compiled forms take it."""
    a = np.asarray(x, dtype=np.float64)
    return np.full(k, float(a)) if a.ndim == 0 else np.ascontiguousarray(a)


def steer(
    world: World, idx: np.ndarray, desired: np.ndarray, speed: np.ndarray | float
) -> tuple[np.ndarray, np.ndarray]:
    """Turn toward the desired direction (at most the turn rate) and move at `speed` only
    while the heading is within the facing tolerance of it; otherwise turn in place."""
    p = world.params
    if _compiled(world):
        k = len(idx)
        out_speed, out_turn = np.empty(k), np.empty(k)
        steer_rows(
            world.heading,
            idx,
            np.asarray(desired, np.float64),
            _per_agent(speed, k),
            p.facing_tolerance,
            p.turn_rate,
            out_speed,
            out_turn,
        )
        return out_speed, out_turn
    error = wrap_angle(desired - world.heading[idx])
    # Facing exactly away, either way round is right; turn left, in both implementations.
    error = np.where(np.abs(error) > np.pi - 1e-9, np.pi, error)
    facing = np.abs(error) < p.facing_tolerance
    speed = np.broadcast_to(np.asarray(speed, dtype=np.float64), error.shape)
    return np.where(facing, speed, 0.0), np.clip(error, -p.turn_rate, p.turn_rate)


def straight(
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


def turn_only(world: World, error: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    tr = world.params.turn_rate
    return np.zeros(len(error)), np.clip(error, -tr, tr)


def avoid_ahead(
    world: World,
    idx: np.ndarray,
    desired: np.ndarray,
    goal_dist: np.ndarray | float,
    ignore: Sequence[np.ndarray] = (),
) -> np.ndarray:
    """Deflect the desired direction away from the nearest thing sensed ahead, when it is
    nearer than the goal and is not one of the agents in `ignore` (the goals themselves).
    The deflection grows linearly from 0 at sense_range to avoid_gain at contact."""
    p = world.params
    if _compiled(world):
        k = len(idx)
        nn, nd = world.nearest_neighbour()
        out = np.empty(k)
        avoid_rows(
            world.pos,
            idx,
            np.asarray(desired, np.float64),
            _per_agent(goal_dist, k),
            np.array(ignore, dtype=np.int64).reshape(len(ignore), k),
            nn,
            nd,
            (p.sense_range, p.sense_cone, p.avoid_gain, CONTACT * p.radius),
            out,
        )
        return out
    dist, bearing, who = sense_ahead(world, idx, desired)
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


def stop_unless(
    ok: np.ndarray, speed: np.ndarray, turn: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    return np.where(ok, speed, 0.0), np.where(ok, turn, 0.0)


def go_to(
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
    d = norm(v)
    body = goal_agent >= 0
    touch = np.where(body, 2.0 * p.radius, 0.0)
    arrive = np.where(body, 3.0 * p.radius, p.arrive_tolerance if tolerance is None else tolerance)
    limit = np.minimum(p.speed, np.maximum(d - touch, 0.0))
    if avoid:
        speed, turn = steer(world, idx, avoid_ahead(world, idx, direction(v), d, ignore), limit)
    else:
        speed, turn = straight(world, idx, direction(v), limit)
    return stop_unless(ok & (d > arrive), speed, turn)


def orbit(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, sense: float
) -> tuple[np.ndarray, np.ndarray]:
    """Circle x (sense +1 counter-clockwise, -1 clockwise) at the radius recorded on entry,
    at full speed or orbit_step round x a tick, whichever is slower. The heading aims at
    the chord that lands back on the circle after one step, corrected toward the radius by
    atan(error / (2 * speed)) (full speed: a slow step still slides round an agent in the
    way)."""
    p = world.params
    out = take_rows(world.pos, idx) - x.pos
    d = norm(out)
    world.memory[idx[entered]] = d[entered]
    radius = world.memory[idx]
    step = np.minimum(p.speed, radius * p.orbit_step)
    chord = np.arcsin(np.clip(step / np.where(radius > 0.0, 2.0 * radius, 1.0), 0.0, 1.0))
    correction = np.arctan((d - radius) / (2.0 * p.speed))
    desired = direction(out) + sense * (np.pi / 2.0 + chord + correction)
    desired = avoid_ahead(world, idx, desired, np.inf, (x.index,))
    speed, turn = steer(world, idx, desired, step)
    return stop_unless(x.valid & (radius > 1e-9) & (d > 0.0), speed, turn)


def away(
    world: World, idx: np.ndarray, x: Resolved, speed: float, avoid: bool = True
) -> tuple[np.ndarray, np.ndarray]:
    v = take_rows(world.pos, idx) - x.pos
    # Standing on X there is no "away": keep the current heading.
    desired = np.where(nonzero(v), direction(v), world.heading[idx])
    if not avoid:
        return stop_unless(x.valid, *straight(world, idx, desired, speed))
    desired = avoid_ahead(world, idx, desired, np.inf, (x.index,))
    return stop_unless(x.valid, *steer(world, idx, desired, speed))


def settle(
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
    speed, turn = go_to(world, idx, goal, at_body, ok, ignore, tolerance=p.midpoint_tolerance)
    v = goal - take_rows(world.pos, idx)
    d = norm(v)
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
