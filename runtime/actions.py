"""The built-in atomic behaviors, vectorised: a(world, idx, entered, *targets) -> (speed
(k,), turn (k,)) for the selected agents; `entered` marks those that started the behavior
this tick. An action whose target is missing stops (speed 0, turn 0); Associate then
clears."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hitabc.runtime.geometry import all_valid, bearing_of, line_goal, line_reach, on_segment
from hitabc.runtime.steering import away, go_to, orbit, settle, stop_unless, turn_only
from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import World, take_rows, wrap_angle

#: a(world, idx, entered, *targets) -> (speed (k,), turn (k,))
Action = Callable[..., tuple[np.ndarray, ...]]

#: The built-in atomic behaviors by name (runtime/primitives.py adds the user's beside them).
BUILTIN_ACTIONS: dict[str, Action] = {}


def _builtin(fn: Action) -> Action:
    BUILTIN_ACTIONS[fn.__name__] = fn
    return fn


@_builtin
def Forward(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.full(len(idx), world.params.speed), np.zeros(len(idx))


@_builtin
def Backward(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.full(len(idx), -0.5 * world.params.speed), np.zeros(len(idx))


@_builtin
def RotateLeft(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.full(len(idx), world.params.turn_rate)


@_builtin
def RotateRight(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.full(len(idx), -world.params.turn_rate)


@_builtin
def Stop(world: World, idx: np.ndarray, entered: np.ndarray) -> tuple[np.ndarray, ...]:
    return np.zeros(len(idx)), np.zeros(len(idx))


@_builtin
def TurnToward(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    speed, turn = turn_only(
        world, bearing_of(x.pos - take_rows(world.pos, idx), world.heading[idx])
    )
    return stop_unless(x.valid, speed, turn)


@_builtin
def TurnAway(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    v = take_rows(world.pos, idx) - x.pos
    speed, turn = turn_only(world, bearing_of(v, world.heading[idx]))
    return stop_unless(x.valid, speed, turn)


@_builtin
def AlignWith(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    speed, turn = turn_only(world, wrap_angle(x.heading - world.heading[idx]))
    return stop_unless(x.valid, speed, turn)


@_builtin
def MoveToward(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return go_to(world, idx, x.pos, x.index, x.valid, (x.index,))


@_builtin
def Approach(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # Straight at X, like MoveAway the other way: the line an agent keeps to stays straight.
    return go_to(world, idx, x.pos, x.index, x.valid, (x.index,), avoid=False)


@_builtin
def MoveAway(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return away(world, idx, x, world.params.speed)


@_builtin
def Retreat(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # Straight away, like Approach toward: the line an endpoint draws stays straight.
    return away(world, idx, x, world.params.speed, avoid=False)


@_builtin
def Orbit(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return orbit(world, idx, entered, x, -1.0)


@_builtin
def OrbitNeg(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    return orbit(world, idx, entered, x, 1.0)


@_builtin
def MoveToLine(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, y: Resolved
) -> tuple[np.ndarray, ...]:
    if np.any(entered):  # the place is chosen on entry only
        rows = np.flatnonzero(entered)
        world.memory[idx[rows]] = line_reach(
            take_rows(world.pos, idx[rows]), x.pos[rows], y.pos[rows]
        )
    goal, t = line_goal(world.memory[idx], x.pos, y.pos, world.params.line_clearance)
    at_body = np.where(t <= 0.0, x.index, -1)
    # The goal keeps clear of the endpoints, so they are obstacles like any other agent.
    return go_to(world, idx, goal, at_body, all_valid(x, y), ())


@_builtin
def MoveToMidpoint(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved, y: Resolved
) -> tuple[np.ndarray, ...]:
    at_body = np.where(x.index == y.index, x.index, -1)
    return settle(world, idx, 0.5 * (x.pos + y.pos), at_body, all_valid(x, y), (x.index, y.index))


@_builtin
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
    goal, _ = on_segment(0.5 * (x.pos + y.pos), a.pos, b.pos, lo)
    ok = all_valid(x, y, a, b)
    return settle(world, idx, goal, np.full(len(idx), -1), ok, (x.index, y.index))


@_builtin
def Associate(
    world: World, idx: np.ndarray, entered: np.ndarray, x: Resolved
) -> tuple[np.ndarray, ...]:
    # An agent is remembered by index (it is followed); anything else as a fixed point.
    world.assoc_valid[idx] = x.valid
    world.assoc_agent[idx] = np.where(x.valid, x.index, -1)
    world.assoc_point[idx] = x.pos
    return np.zeros(len(idx)), np.zeros(len(idx))
