"""The built-in features, vectorised: f(world, idx, *targets) -> (k,) float64, one value a
selected agent. Every feature reads 0.0 when any of its targets is missing (Resolved.valid
False)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hitabc.runtime.geometry import (
    all_valid,
    bearing_of,
    nonzero,
    norm,
    on_segment,
    sense_ahead,
)
from hitabc.runtime.targets import Resolved
from hitabc.runtime.world import World, row_dot, take_rows, wrap_angle

#: f(world, idx, *targets) -> (k,) float64
Feature = Callable[..., np.ndarray]

#: The built-in features by name (runtime/primitives.py adds the user's beside them).
BUILTIN_FEATURES: dict[str, Feature] = {}


def _builtin(fn: Feature) -> Feature:
    BUILTIN_FEATURES[fn.__name__] = fn
    return fn


@_builtin
def DistanceTo(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    return np.where(x.valid, norm(x.pos - take_rows(world.pos, idx)), 0.0)


@_builtin
def AngleTo(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    angle = bearing_of(x.pos - take_rows(world.pos, idx), world.heading[idx])
    return np.where(x.valid, np.degrees(angle), 0.0)


@_builtin
def HeadingDiff(world: World, idx: np.ndarray, x: Resolved) -> np.ndarray:
    return np.where(x.valid, np.degrees(wrap_angle(x.heading - world.heading[idx])), 0.0)


@_builtin
def DirectionSimilarity(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    p = take_rows(world.pos, idx)
    va, vb = a.pos - p, b.pos - p
    scale = norm(va) * norm(vb)
    cos = row_dot(va, vb) / np.where(scale > 0.0, scale, 1.0)
    return np.where(all_valid(a, b) & (scale > 0.0), np.clip(cos, -1.0, 1.0), 0.0)


@_builtin
def DirectionAngle(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    """DirectionSimilarity's angle with its side: signed, from agent->A to agent->B."""
    p = take_rows(world.pos, idx)
    u, v = a.pos - p, b.pos - p
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    defined = nonzero(u) & nonzero(v)
    angle = np.degrees(np.arctan2(cross, row_dot(u, v)))
    angle = np.where(angle <= -180.0, 180.0, angle)  # the range is (-180, 180]
    return np.where(all_valid(a, b) & defined, angle, 0.0)


@_builtin
def Between(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    # The same agent or point gives da == db exactly, hence 0, without a special case.
    p = take_rows(world.pos, idx)
    da, db = norm(a.pos - p), norm(b.pos - p)
    total = da + db
    value = (da - db) / np.where(total > 0.0, total, 1.0)
    return np.where(all_valid(a, b), value, 0.0)


@_builtin
def DistanceBetween(world: World, idx: np.ndarray, a: Resolved, b: Resolved) -> np.ndarray:
    p = take_rows(world.pos, idx)
    nearest, _ = on_segment(p, a.pos, b.pos, 0.0)
    return np.where(all_valid(a, b), norm(p - nearest), 0.0)


@_builtin
def RelativeDirection(
    world: World, idx: np.ndarray, a: Resolved, b: Resolved, c: Resolved
) -> np.ndarray:
    # atan2(u x v, u . v) stays accurate near 0 and 180 degrees, unlike acos of a cosine.
    u, v = b.pos - a.pos, c.pos - a.pos
    cross = u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0]
    dot = row_dot(u, v)
    # A zero vector has no direction; without the guard atan2 would read the sign of a 0.0.
    defined = nonzero(u) & nonzero(v)
    angle = np.degrees(np.arctan2(cross, dot))
    angle = np.where(angle <= -180.0, 180.0, angle)  # the range is (-180, 180]
    return np.where(all_valid(a, b, c) & defined, angle, 0.0)


@_builtin
def Obstacle(world: World, idx: np.ndarray) -> np.ndarray:
    dist, _, _ = sense_ahead(world, idx)
    return np.isfinite(dist).astype(np.float64)


@_builtin
def Speed(world: World, idx: np.ndarray) -> np.ndarray:
    if world.prev_pos is None:
        return np.zeros(len(idx))
    d = take_rows(world.pos, idx) - take_rows(world.prev_pos, idx)
    return np.hypot(d[:, 0], d[:, 1])
