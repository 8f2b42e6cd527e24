"""Compiled forms of the steering every moving primitive shares (runtime/steering.py): the
avoidance of what is sensed ahead with the slide along a touching agent (avoid_ahead), and
the turn toward a desired direction (steer). Each walks the steering agents once instead of
making some forty numpy calls, and computes what the numpy form computes, operation for
operation (the same IEEE operations in the same order; atan2, cos, sin and hypot from the
same C library), so runs stay the same bit for bit; tests/test_kernels.py compares both on
random worlds. Used in worlds of KERNEL_MIN_AGENTS or more without obstacle circles or
boxes; the numpy forms stay the reference and serve every other world."""

from __future__ import annotations

import math

import numpy as np

from hitabc.runtime.jit import kernel

_TWO_PI = 2.0 * math.pi


@kernel
def wrap_one(a: float) -> float:  # pragma: no cover - compiled
    """world.wrap_angle of one value, bit for bit: pi - np.mod(pi - a, 2 pi), with the
    fast path's additions for -2 pi < u < 4 pi and numpy's floating remainder (fmod, then
    2 pi added to a negative remainder, +0.0 for a zero one) for any other u."""
    u = math.pi - a
    if u > -_TWO_PI and u < 2.0 * _TWO_PI:
        m = (u + (_TWO_PI if u < 0.0 else 0.0)) - (_TWO_PI if u >= _TWO_PI else 0.0)
    else:
        m = np.fmod(u, _TWO_PI)
        if m != 0.0:  # NaN included, as numpy's `if (mod)`
            if m < 0.0:
                m += _TWO_PI
        else:
            m = 0.0
    return math.pi - m


@kernel
def clip_one(x: float, lo: float, hi: float) -> float:  # pragma: no cover - compiled
    """np.clip of one value, as numpy's loop computes it: NaN stays NaN, else
    (x > lo ? x : lo), then (that < hi ? that : hi)."""
    if x != x:
        return x
    m = x if x > lo else lo
    return m if m < hi else hi


@kernel
def _libm(x: np.ndarray, y: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty((4, len(x)))
    for i in range(len(x)):
        out[0, i] = math.atan2(y[i], x[i])
        out[1, i] = math.cos(x[i])
        out[2, i] = math.sin(x[i])
        out[3, i] = math.hypot(x[i], y[i])
    return out


_agrees: bool | None = None


def libm_agrees() -> bool:
    """Whether the compiled atan2, cos, sin and hypot give numpy's bits on this machine,
    tested once a process on a few thousand values. They do where numpy calls the C
    library, as on this project's machines; a numpy that uses vector math of its own
    (SVML on AVX-512) may not, and there steering keeps its numpy forms."""
    global _agrees
    if _agrees is None:
        rng = np.random.default_rng(0)
        x = np.concatenate([rng.normal(0.0, 4.0, 2000), rng.uniform(-1e3, 1e3, 2000)])
        y = np.concatenate([rng.normal(0.0, 4.0, 2000), rng.uniform(-1e3, 1e3, 2000)])
        want = np.stack([np.arctan2(y, x), np.cos(x), np.sin(x), np.hypot(x, y)])
        _agrees = bool(np.array_equal(_libm(x, y), want))
    return _agrees


@kernel
def avoid_rows(  # pragma: no cover - compiled
    pos: np.ndarray,
    idx: np.ndarray,
    desired: np.ndarray,
    goal_dist: np.ndarray,
    ignore: np.ndarray,
    nn: np.ndarray,
    nd: np.ndarray,
    sensing: tuple[float, float, float, float],
    out: np.ndarray,
) -> None:
    """steering.avoid_ahead of a world without obstacles or boxes into `out`: for each
    steering agent idx[r], its nearest agent (nn, nd) sensed in the cone round desired[r],
    the deflection when that agent is nearer than goal_dist[r] and not the agent of any
    row of `ignore` at column r, then the slide along a touching nearest agent. sensing is
    (sense_range, sense_cone, avoid_gain, contact distance)."""
    reach, cone, gain, touch = sensing
    for r in range(len(idx)):
        i, h = idx[r], desired[r]
        j, dn = nn[i], nd[i]
        jj = max(j, 0)
        bx, by = pos[jj, 0] - pos[i, 0], pos[jj, 1] - pos[i, 1]
        # geometry.nonzero and bearing_of
        nz = (
            ((bx != 0.0 or by != 0.0) and not (math.isnan(bx) or math.isnan(by)))
            or math.isinf(bx)
            or math.isinf(by)
        )
        bearing = wrap_one(math.atan2(by, bx) - h) if nz else 0.0
        seen = j >= 0 and dn <= reach and abs(bearing) <= cone
        dist = dn if seen else math.inf
        if not seen:
            bearing = 0.0
        who = j if seen else -1
        act = math.isfinite(dist) and dist < goal_dist[r]
        for a in range(ignore.shape[0]):
            if who >= 0 and who == ignore[a, r]:
                act = False
        d = h
        if act:
            strength = clip_one(1.0 - dist / reach, 0.0, 1.0)
            side = -1.0 if bearing > 0.0 else 1.0
            d = h + side * gain * strength
        # steering._slide
        if j >= 0 and dn < touch and dn > 0.0:
            n0 = (pos[j, 0] - pos[i, 0]) / dn
            n1 = (pos[j, 1] - pos[i, 1]) / dn
            u0, u1 = math.cos(d), math.sin(d)
            press = u0 * n0
            press += 0.0  # world.row_dot's accumulator: -0.0 becomes +0.0
            press += u1 * n1
            t0, t1 = u0 - press * n0, u1 - press * n1
            if press > 0.0:
                d = d + math.pi / 2.0 if math.hypot(t0, t1) < 1e-9 else math.atan2(t1, t0)
        out[r] = d


@kernel
def steer_rows(  # pragma: no cover - compiled
    heading: np.ndarray,
    idx: np.ndarray,
    desired: np.ndarray,
    speed: np.ndarray,
    facing_tolerance: float,
    turn_rate: float,
    out_speed: np.ndarray,
    out_turn: np.ndarray,
) -> None:
    """steering.steer into out_speed and out_turn: turn toward desired[r] (at most the turn
    rate), moving at speed[r] only while facing within the tolerance; facing exactly away
    turns left."""
    almost_pi = math.pi - 1e-9
    for r in range(len(idx)):
        e = wrap_one(desired[r] - heading[idx[r]])
        if abs(e) > almost_pi:
            e = math.pi
        out_speed[r] = speed[r] if abs(e) < facing_tolerance else 0.0
        out_turn[r] = clip_one(e, -turn_rate, turn_rate)
