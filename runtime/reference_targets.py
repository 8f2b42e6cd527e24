"""The test oracle's targets: markers, self, the associated target and closest agents in a
scope, resolved for one agent at a time by brute force (runtime/reference_primitives.py
reads them); on a toroidal field, the short way round."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hitabc.library.model import Target
from hitabc.runtime.targets import target_key
from hitabc.runtime.world import TIE_DECIMALS, World


@dataclass(frozen=True)
class RefTarget:
    """One resolved target; a missing one has valid False and the querier's own pose."""

    x: float
    y: float
    heading: float
    valid: bool
    index: int


def xy(world: World, i: int) -> tuple[float, float]:
    return float(world.pos[i, 0]), float(world.pos[i, 1])


def squared_distance(world: World, i: int, j: int) -> float:
    """Straight across the field, as collisions and the shared neighbour query measure."""
    dx = float(world.pos[j, 0]) - float(world.pos[i, 0])
    dy = float(world.pos[j, 1]) - float(world.pos[i, 1])
    return dx * dx + dy * dy


def sensed_distance(world: World, i: int, j: int) -> float:
    """The squared distance targets are ranked by: the short way round a toroidal field."""
    dx = float(world.pos[j, 0]) - float(world.pos[i, 0])
    dy = float(world.pos[j, 1]) - float(world.pos[i, 1])
    dx, dy = _short_way(world, dx, dy)
    return dx * dx + dy * dy


def _short_way(world: World, dx: float, dy: float) -> tuple[float, float]:
    """A displacement on a toroidal field the short way round (the minimum image)."""
    if not world.params.toroidal:
        return dx, dy
    w, h = float(world.params.width), float(world.params.height)
    return dx - w * float(np.round(dx / w)), dy - h * float(np.round(dy / h))


def _image_for(world: World, i: int, t: RefTarget) -> RefTarget:
    """Target t as agent i sees it: on a toroidal field, its image nearest i."""
    if not world.params.toroidal:
        return t
    px, py = float(world.pos[i, 0]), float(world.pos[i, 1])
    dx, dy = _short_way(world, t.x - px, t.y - py)
    return RefTarget(px + dx, py + dy, t.heading, t.valid, t.index)


def _agent_target(world: World, i: int, j: int) -> RefTarget:
    if j < 0:
        return RefTarget(*xy(world, i), float(world.heading[i]), False, -1)
    return RefTarget(*xy(world, j), float(world.heading[j]), True, j)


# -- targets ------------------------------------------------------------------------------


def closest_ref(world: World, i: int, scope: str, group: int, rank: int) -> int:
    """The rank-th closest candidate of agent i in the scope, by distance then lower index."""
    ctrl = int(world.controller[i])
    if ctrl < 0 or (scope == "mine" and int(world.group[i]) < 0):
        return -1
    up = world.ctl_parent
    above = int(up[ctrl]) if up is not None and ctrl < len(up) else -1
    if scope == "grandparent" and above < 0:
        return -1
    candidates = []
    for j in range(world.n):
        other = int(world.controller[j])
        if scope == "grandparent":
            if j == i or other < 0 or up is None or int(up[other]) != above:
                continue
        elif j == i or other != ctrl:
            continue
        if scope == "mine" and int(world.group[j]) != int(world.group[i]):
            continue
        if scope == "group" and int(world.group[j]) != group:
            continue
        candidates.append((tie(sensed_distance(world, i, j)), j))
    candidates.sort()
    return candidates[rank - 1][1] if len(candidates) >= rank else -1


def resolve_ref(world: World, expr: Target, i: int) -> RefTarget:
    return _image_for(world, i, _resolve_ref(world, expr, i))


def _resolve_ref(world: World, expr: Target, i: int) -> RefTarget:
    key = target_key(expr)
    if key[0] == "self":
        return _agent_target(world, i, i)
    if key[0] == "marker":
        if key[1] not in world.markers:
            return _agent_target(world, i, -1)
        mx, my = world.markers[key[1]]
        return RefTarget(float(mx), float(my), 0.0, True, -1)
    if key[0] == "associated":
        if not world.assoc_valid[i]:
            return _agent_target(world, i, -1)
        j = int(world.assoc_agent[i])
        if j >= 0:
            return _agent_target(world, i, j)
        return RefTarget(
            float(world.assoc_point[i, 0]), float(world.assoc_point[i, 1]), 0.0, True, -1
        )
    return _agent_target(world, i, closest_ref(world, i, key[1], key[2], key[3]))


def tie(d2: float) -> float:
    """A squared distance as ranked: its distance rounded like World's tie_key."""
    return round(math.sqrt(d2), TIE_DECIMALS)
