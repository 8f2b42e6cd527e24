"""The test oracle: target resolution, features, atomic behaviors and motion written per
agent with brute-force loops and the math module, for obviousness rather than speed."""

from __future__ import annotations

import math

import numpy as np

from hitabc.runtime.reference_targets import (
    RefTarget,
    squared_distance,
    tie,
    xy,
)
from hitabc.runtime.reference_targets import closest_ref as closest_ref  # re-exported
from hitabc.runtime.reference_targets import resolve_ref as resolve_ref  # re-exported
from hitabc.runtime.world import (
    CONTACT,
    GOLDEN_ANGLE,
    PUSH_MARGIN,
    REVERT_ROUNDS,
    World,
)


def wrap(a: float) -> float:
    """Wrap radians into (-pi, pi]."""
    return math.pi - (math.pi - a) % (2.0 * math.pi)


def clip(v: float, lo: float, hi: float) -> float:
    return max(lo, min(hi, v))


def nearest_neighbour_ref(world: World, i: int) -> tuple[int, float]:
    best, best_d2 = -1, math.inf
    for j in range(world.n):
        if j != i:
            d2 = squared_distance(world, i, j)
            if best < 0 or tie(d2) < tie(best_d2):
                best, best_d2 = j, d2
    return best, math.sqrt(best_d2)


def sense_ahead_ref(world: World, i: int, toward: float | None = None) -> tuple[float, float, int]:
    """(distance, bearing, agent index or -1): nearest agent or obstacle in the cone around
    the heading, or around the direction `toward` when given."""
    px, py = xy(world, i)
    h = float(world.heading[i]) if toward is None else toward
    reach, cone = world.params.sense_range, world.params.sense_cone
    best = (math.inf, 0.0, -1)
    j, d = nearest_neighbour_ref(world, i)
    if j >= 0:
        b = _bearing(float(world.pos[j, 0]) - px, float(world.pos[j, 1]) - py, h)
        if d <= reach and abs(b) <= cone:
            best = (d, b, j)
    for cx, cy, cr in world.obstacles:
        vx, vy = float(cx) - px, float(cy) - py
        dc = math.hypot(vx, vy)
        surface = dc - float(cr)
        half = math.asin(clip(float(cr) / dc, 0.0, 1.0)) if dc > 0 else math.pi / 2
        b = wrap(math.atan2(vy, vx) - h)
        if surface <= reach and abs(b) <= cone + half and surface < best[0]:
            best = (surface, b, -1)
    for x0, y0, x1, y1 in world.boxes:  # boxes: from their nearest point
        b = wrap(math.atan2((ny := clip(py, y0, y1)) - py, (nx := clip(px, x0, x1)) - px) - h)
        if (s := math.dist((px, py), (nx, ny))) <= reach and abs(b) <= cone and s < best[0]:
            best = (s, b, -1)
    return best


# -- features -----------------------------------------------------------------------------


def _bearing(vx: float, vy: float, heading: float) -> float:
    if math.hypot(vx, vy) == 0.0:
        return 0.0
    return wrap(math.atan2(vy, vx) - heading)


def _segment_point(
    px: float, py: float, a: RefTarget, b: RefTarget, clearance: float = 0.0
) -> tuple[float, ...]:
    """geometry.on_segment for one point."""
    abx, aby = b.x - a.x, b.y - a.y
    length2 = abx * abx + aby * aby
    if length2 == 0.0:
        return a.x, a.y, 0.0
    lo = min(clearance / math.sqrt(length2), 0.5)
    t = clip(((px - a.x) * abx + (py - a.y) * aby) / length2, lo, 1.0 - lo)
    return a.x + t * abx, a.y + t * aby, t


def _line_reach_ref(px: float, py: float, a: RefTarget, b: RefTarget) -> float:
    """geometry.line_reach for one agent."""
    bax, bay = a.x - b.x, a.y - b.y
    length = math.hypot(bax, bay)
    return abs(((px - b.x) * bax + (py - b.y) * bay) / length) if length > 0.0 else 0.0


def _line_goal_ref(reach: float, a: RefTarget, b: RefTarget, clearance: float) -> tuple[float, ...]:
    """geometry.line_goal for one agent."""
    abx, aby = b.x - a.x, b.y - a.y
    length = math.hypot(abx, aby)
    if length == 0.0:
        return a.x, a.y, 0.0
    lo = min(clearance / length, 0.5)
    t = clip(1.0 - reach / length, lo, 1.0 - lo)
    return a.x + t * abx, a.y + t * aby, t


def feature_ref(name: str, world: World, i: int, *targets: RefTarget) -> float:
    """The feature `name` for agent i; 0.0 when any target is missing."""
    if any(not t.valid for t in targets):
        return 0.0
    px, py = xy(world, i)
    h = float(world.heading[i])
    if name == "DistanceTo":
        return math.hypot(targets[0].x - px, targets[0].y - py)
    if name == "AngleTo":
        return math.degrees(_bearing(targets[0].x - px, targets[0].y - py, h))
    if name == "HeadingDiff":
        return math.degrees(wrap(targets[0].heading - h))
    if name == "DirectionSimilarity":
        a, b = targets
        ax, ay, bx, by = a.x - px, a.y - py, b.x - px, b.y - py
        scale = math.hypot(ax, ay) * math.hypot(bx, by)
        return 0.0 if scale == 0.0 else clip((ax * bx + ay * by) / scale, -1.0, 1.0)
    if name == "Between":
        da = math.hypot(targets[0].x - px, targets[0].y - py)
        db = math.hypot(targets[1].x - px, targets[1].y - py)
        return 0.0 if da + db == 0.0 else (da - db) / (da + db)
    if name == "DistanceBetween":
        qx, qy, _ = _segment_point(px, py, targets[0], targets[1])
        return math.hypot(px - qx, py - qy)
    if name in ("RelativeDirection", "DirectionAngle"):  # DirectionAngle's A is the agent
        a, b, c = targets if len(targets) == 3 else (RefTarget(px, py, h, True, i), *targets)
        ux, uy, vx, vy = b.x - a.x, b.y - a.y, c.x - a.x, c.y - a.y
        if math.hypot(ux, uy) == 0.0 or math.hypot(vx, vy) == 0.0:
            return 0.0
        angle = math.degrees(math.atan2(ux * vy - uy * vx, ux * vx + uy * vy))
        return 180.0 if angle <= -180.0 else angle
    if name == "Obstacle":
        return 1.0 if math.isfinite(sense_ahead_ref(world, i)[0]) else 0.0
    if name == "Speed":
        if world.prev_pos is None:
            return 0.0
        return math.hypot(px - float(world.prev_pos[i, 0]), py - float(world.prev_pos[i, 1]))
    raise KeyError(name)


# -- actions ------------------------------------------------------------------------------


def _steer(world: World, i: int, desired: float, speed: float) -> tuple[float, float]:
    p = world.params
    error = wrap(desired - float(world.heading[i]))
    if abs(error) > math.pi - 1e-9:
        error = math.pi
    moving = speed if abs(error) < p.facing_tolerance else 0.0
    return moving, clip(error, -p.turn_rate, p.turn_rate)


def _straight(world: World, i: int, desired: float, speed: float) -> tuple[float, float]:
    """steering.straight for one agent."""
    tr = world.params.turn_rate
    error = wrap(desired - float(world.heading[i]))
    back = abs(error) > math.pi / 2
    end_error = wrap(error + math.pi) if back else error
    moving = (-speed if back else speed) if abs(end_error) <= tr else 0.0
    return moving, clip(end_error, -tr, tr)


def _avoid(
    world: World, i: int, desired: float, goal_dist: float, ignore: tuple[int, ...]
) -> float:
    dist, bearing, who = sense_ahead_ref(world, i, desired)
    p = world.params
    if math.isfinite(dist) and dist < goal_dist and not (who >= 0 and who in ignore):
        strength = clip(1.0 - dist / p.sense_range, 0.0, 1.0)
        side = -1.0 if bearing > 0 else 1.0
        desired = desired + side * p.avoid_gain * strength
    return _slide_ref(world, i, desired)


def _slide_ref(world: World, i: int, desired: float) -> float:
    """In contact with its nearest agent, drop the part of the direction that presses on it."""
    j, d = nearest_neighbour_ref(world, i)
    if j < 0 or d >= CONTACT * world.params.radius or d == 0.0:
        return desired
    px, py = xy(world, i)
    nx, ny = (float(world.pos[j, 0]) - px) / d, (float(world.pos[j, 1]) - py) / d
    dx, dy = math.cos(desired), math.sin(desired)
    press = dx * nx + dy * ny
    if press <= 0.0:
        return desired
    tx, ty = dx - press * nx, dy - press * ny
    if math.hypot(tx, ty) < 1e-9:
        return desired + math.pi / 2.0
    return math.atan2(ty, tx)


def _go_to(
    world: World,
    i: int,
    gx: float,
    gy: float,
    body: int,
    ignore: tuple[int, ...],
    avoid: bool = True,
    tolerance: float | None = None,
) -> tuple[float, float]:
    p = world.params
    px, py = xy(world, i)
    d = math.hypot(gx - px, gy - py)
    point = p.arrive_tolerance if tolerance is None else tolerance
    touch, arrive = (2 * p.radius, 3 * p.radius) if body >= 0 else (0.0, point)
    if d <= arrive:
        return 0.0, 0.0
    desired = math.atan2(gy - py, gx - px)
    if not avoid:
        return _straight(world, i, desired, min(p.speed, max(d - touch, 0.0)))
    desired = _avoid(world, i, desired, d, ignore)
    return _steer(world, i, desired, min(p.speed, max(d - touch, 0.0)))


def _settle(
    world: World, i: int, gx: float, gy: float, body: int, ignore: tuple[int, ...]
) -> tuple[float, float]:
    """steering.settle for one agent (its targets are valid)."""
    p = world.params
    px, py = xy(world, i)
    h = float(world.heading[i])
    d = math.hypot(gx - px, gy - py)
    c, sn = math.cos(h), math.sin(h)
    behind = -((gx - px) * c + (gy - py) * sn)
    aside = abs((gy - py) * c - (gx - px) * sn)
    rear = behind > 0.0 and aside < behind * math.tan(p.facing_tolerance)
    if body < 0 and p.midpoint_tolerance < d <= p.shuffle_reach and rear:
        return -min(p.speed, behind), 0.0  # back up rather than turn round
    return _go_to(world, i, gx, gy, body, ignore, tolerance=p.midpoint_tolerance)


def _orbit(world: World, i: int, entered: bool, x: RefTarget, sense: float) -> tuple[float, float]:
    p = world.params
    px, py = xy(world, i)
    ox, oy = px - x.x, py - x.y
    d = math.hypot(ox, oy)
    if entered:
        world.memory[i] = d
    radius = float(world.memory[i])
    if not x.valid or radius <= 1e-9 or d == 0.0:
        return 0.0, 0.0
    step = min(p.speed, radius * p.orbit_step)
    chord = math.asin(clip(step / (2 * radius), 0.0, 1.0))
    correction = math.atan((d - radius) / (2 * p.speed))
    desired = math.atan2(oy, ox) + sense * (math.pi / 2 + chord + correction)
    desired = _avoid(world, i, desired, math.inf, (x.index,))
    return _steer(world, i, desired, step)


def action_ref(
    name: str, world: World, i: int, entered: bool, *targets: RefTarget
) -> tuple[float, float]:
    """(speed, turn) of the atomic behavior `name` for agent i. Associate and Orbit write
    the agent's association and memory as the vectorised versions do."""
    p = world.params
    simple = {
        "Forward": (p.speed, 0.0),
        "Backward": (-0.5 * p.speed, 0.0),
        "RotateLeft": (0.0, p.turn_rate),
        "RotateRight": (0.0, -p.turn_rate),
        "Stop": (0.0, 0.0),
    }
    if name in simple:
        return simple[name]
    if name == "Associate":
        x = targets[0]
        world.assoc_valid[i] = x.valid
        world.assoc_agent[i] = x.index if x.valid else -1
        world.assoc_point[i] = (x.x, x.y)
        return 0.0, 0.0
    if name == "MoveToLine" and entered:  # remembered even when a target is missing
        world.memory[i] = _line_reach_ref(*xy(world, i), targets[0], targets[1])
    if name in ("Orbit", "OrbitNeg"):
        return _orbit(world, i, entered, targets[0], -1.0 if name == "Orbit" else 1.0)
    if any(not t.valid for t in targets):
        return 0.0, 0.0
    return _steering_action(name, world, i, *targets)


def _steering_action(name: str, world: World, i: int, *targets: RefTarget) -> tuple[float, float]:
    p = world.params
    px, py = xy(world, i)
    h = float(world.heading[i])
    x = targets[0]
    if name == "TurnToward":
        return 0.0, clip(_bearing(x.x - px, x.y - py, h), -p.turn_rate, p.turn_rate)
    if name == "TurnAway":
        return 0.0, clip(_bearing(px - x.x, py - x.y, h), -p.turn_rate, p.turn_rate)
    if name == "AlignWith":
        return 0.0, clip(wrap(x.heading - h), -p.turn_rate, p.turn_rate)
    if name == "MoveToward":
        return _go_to(world, i, x.x, x.y, x.index, (x.index,))
    if name == "Approach":
        return _go_to(world, i, x.x, x.y, x.index, (x.index,), avoid=False)
    if name in ("MoveAway", "Retreat"):
        vx, vy = px - x.x, py - x.y
        desired = math.atan2(vy, vx) if math.hypot(vx, vy) > 0 else h
        if name == "Retreat":
            return _straight(world, i, desired, p.speed)
        return _steer(world, i, _avoid(world, i, desired, math.inf, (x.index,)), p.speed)
    y = targets[1]
    if name == "MoveToLine":
        gx, gy, t = _line_goal_ref(float(world.memory[i]), x, y, world.params.line_clearance)
        body = x.index if t <= 0.0 else -1
        return _go_to(world, i, gx, gy, body, ())
    if name == "MoveToMidpoint":
        body = x.index if x.index == y.index else -1
        return _settle(world, i, 0.5 * (x.x + y.x), 0.5 * (x.y + y.y), body, (x.index, y.index))
    if name == "MoveToMidpointOn":
        gx, gy, _ = _segment_point(
            0.5 * (x.x + y.x), 0.5 * (x.y + y.y), targets[2], targets[3], p.line_clearance
        )
        return _settle(world, i, gx, gy, -1, (x.index, y.index))
    raise KeyError(name)


# -- motion -------------------------------------------------------------------------------


def step_motion_ref(world: World, speeds: list[float], turns: list[float]) -> None:
    """World.step_motion, one agent and one pair at a time."""
    p = world.params
    before = [xy(world, i) for i in range(world.n)]
    world.prev_pos = np.array(before, dtype=np.float64).reshape(world.n, 2)
    moving = [clip(float(speeds[i]), -p.speed, p.speed) != 0.0 for i in range(world.n)]
    for i in range(world.n):
        turn = clip(float(turns[i]), -p.turn_rate, p.turn_rate)
        speed = clip(float(speeds[i]), -p.speed, p.speed)
        h = wrap(float(world.heading[i]) + turn)
        world.heading[i] = h
        world.pos[i, 0] += speed * math.cos(h)
        world.pos[i, 1] += speed * math.sin(h)
    world.invalidate()
    _keep_in_bounds_ref(world)
    pairs = _touching_ref(world)
    for _ in range(p.collision_passes):
        if not pairs:
            return
        _separate_ref(world, pairs, moving)
        _keep_in_bounds_ref(world)
        pairs = _touching_ref(world)
    for _ in range(REVERT_ROUNDS):
        stuck = {
            k
            for pair in pairs
            for k in _pressing_ref(world, pair, before)
            if xy(world, k) != before[k]
        }
        if not stuck:
            return
        for k in stuck:
            world.pos[k] = before[k]
        pairs = _touching_ref(world)


def _pressing_ref(
    world: World, pair: tuple[int, int], before: list[tuple[float, float]]
) -> tuple[int, ...]:
    """world._pressing for one pair."""
    i, j = pair
    nx, ny = before[j][0] - before[i][0], before[j][1] - before[i][1]
    (xi, yi), (xj, yj) = xy(world, i), xy(world, j)
    closing_i = (xi - before[i][0]) * nx + (yi - before[i][1]) * ny
    closing_j = -((xj - before[j][0]) * nx + (yj - before[j][1]) * ny)
    return ((i,) if closing_i >= closing_j else ()) + ((j,) if closing_j >= closing_i else ())


def _touching_ref(world: World) -> list[tuple[int, int]]:
    reach2 = (2 * world.params.radius) ** 2
    return [
        (i, j)
        for i in range(world.n)
        for j in range(i + 1, world.n)
        if squared_distance(world, i, j) <= reach2
    ]


def _separate_ref(world: World, pairs: list[tuple[int, int]], moving: list[bool]) -> None:
    gap = (2 + PUSH_MARGIN) * world.params.radius
    delta = [[0.0, 0.0] for _ in range(world.n)]
    for i, j in pairs:
        dx = float(world.pos[j, 0]) - float(world.pos[i, 0])
        dy = float(world.pos[j, 1]) - float(world.pos[i, 1])
        dist = math.hypot(dx, dy)
        if dist == 0.0:
            dx, dy, dist, overlap = math.cos(i * GOLDEN_ANGLE), math.sin(i * GOLDEN_ANGLE), 1.0, gap
        else:
            overlap = gap - dist
        share_i = 0.5
        if world.params.hold_ground and moving[i] != moving[j]:
            share_i = 1.0 if moving[i] else 0.0
        for k, v in ((0, dx), (1, dy)):
            delta[i][k] -= v * overlap * share_i / dist
            delta[j][k] += v * overlap * (1.0 - share_i) / dist
    for i in range(world.n):
        world.pos[i, 0] += delta[i][0]
        world.pos[i, 1] += delta[i][1]


def _keep_in_bounds_ref(world: World) -> None:
    p = world.params
    r = p.radius
    for cx, cy, cr in world.obstacles:
        for i in range(world.n):
            dx, dy = float(world.pos[i, 0]) - cx, float(world.pos[i, 1]) - cy
            dist = math.hypot(dx, dy)
            if dist < cr + r:
                if dist == 0.0:
                    dx, dy, dist = math.cos(i * GOLDEN_ANGLE), math.sin(i * GOLDEN_ANGLE), 1.0
                world.pos[i] = (
                    cx + dx * (cr + (1 + PUSH_MARGIN) * r) / dist,
                    cy + dy * (cr + (1 + PUSH_MARGIN) * r) / dist,
                )
    for i in range(world.n):
        world.pos[i, 0] = clip(float(world.pos[i, 0]), r, p.width - r)
        world.pos[i, 1] = clip(float(world.pos[i, 1]), r, p.height - r)
