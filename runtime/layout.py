"""Worlds laid out by a scenario (docs/language.md, Scenarios): its field, its markers at
positions or at random in a region, circle and box obstacles, and each group's placement."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hitabc.core.errors import RunError
from hitabc.library.scenario_data import Placement
from hitabc.library.scenario_data import Scenario as ScenarioDecl
from hitabc.runtime.program import Instance, RuntimeProgram
from hitabc.runtime.scenario import (
    AREA_PER_AGENT,
    LINE_ROOM,
    MIN_SIDE,
    MIN_START,
    Hierarchy,
    Scenario,
)
from hitabc.runtime.world import World, WorldParams, wrap_angle

#: The placement of a group the scenario does not place: at random in the default region.
_ANYWHERE = Placement(None, None, "random", None)


def _group_name(program: RuntimeProgram, hierarchy: Hierarchy, agent: tuple[str, int, int]) -> str:
    type_, ctl, group = agent
    if ctl < 0:
        return type_
    return program.controllers[hierarchy.ctl_type[ctl]].groups[group].name


def laid_out(
    program: RuntimeProgram,
    entry: Instance,
    hierarchy: Hierarchy,
    agents: list[tuple[str, int, int]],
    rng: np.random.Generator,
    teams: int,
    params: WorldParams | None,
    spacing: float | None,
    scenario: ScenarioDecl,
) -> Scenario:
    """A world laid out by a scenario: its field (or one sized as the paper's), its markers
    (drawn first, in order, when random), obstacles, then each group's agents."""
    n = len(agents)
    world_params, default = _field(scenario, n, teams, params, spacing)
    width, height = world_params.width, world_params.height
    markers = _markers(program, scenario, width, height, rng)
    # Agents in the order the paper's world has them: by type, then as the hierarchy made them.
    type_names = [a[0] for a in agents]
    types = sorted(set(type_names))
    order = sorted(range(n), key=lambda i: (types.index(type_names[i]), i))
    rows = [agents[i] for i in order]
    world = World.from_arrays(
        np.zeros((n, 2)),
        agent_type=np.array([types.index(r[0]) for r in rows]),
        controller=np.array([r[1] for r in rows]),
        group=np.array([r[2] for r in rows]),
        params=world_params,
        markers=markers,
        obstacles=np.array(
            [
                (o.center[0], o.center[1], o.radius)
                for o in scenario.obstacles
                if o.kind == "circle" and o.center is not None
            ],
            dtype=np.float64,
        ).reshape(-1, 3),
    )
    boxes = [o.region for o in scenario.obstacles if o.kind == "box"]
    world.boxes = np.array(boxes, dtype=np.float64).reshape(-1, 4)
    names = [_group_name(program, hierarchy, r) for r in rows]
    _place(world, names, scenario.place, default, rng)
    world.invalidate()
    return Scenario(world, hierarchy, entry, [r[0] for r in rows])


def _field(
    scenario: ScenarioDecl,
    n: int,
    teams: int,
    params: WorldParams | None,
    spacing: float | None,
) -> tuple[WorldParams, tuple[float, float, float, float]]:
    """The world's parameters with the scenario's field (or the paper's, sized for n agents),
    and the region agents start in when their placement names none."""
    base = params or WorldParams()
    f = scenario.field
    inner = math.sqrt(n * (spacing or AREA_PER_AGENT))
    default: tuple[float, float, float, float]
    if f is not None:
        width, height = float(f.width), float(f.height)
        default = (1.0, 1.0, width - 1.0, height - 1.0)
    else:
        width = height = max(MIN_SIDE, 3.0 * inner, LINE_ROOM * (n // max(teams, 1)))
        start = max(MIN_START, inner)
        lo = (width - start) / 2.0
        default = (lo, lo, lo + start, lo + start)
    world_params = WorldParams(
        **{
            **base.__dict__,
            "width": width,
            "height": height,
            "toroidal": f is not None and f.edges == "toroidal",
        }
    )
    return world_params, default


def _markers(
    program: RuntimeProgram,
    scenario: ScenarioDecl,
    width: float,
    height: float,
    rng: np.random.Generator,
) -> dict[str, tuple[float, float]]:
    """Every marker a target names at the field's centre, but those the scenario places
    (drawn from the seed, in order, when random in a region)."""
    markers = {
        str(t.name): (width / 2, height / 2) for t in program.targets.values() if t.kind == "marker"
    }
    for name, m in scenario.markers.items():
        if m.at is not None:
            markers[name] = (float(m.at[0]), float(m.at[1]))
        elif m.region is not None:
            x0, y0, x1, y1 = m.region
            markers[name] = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
    return markers


def _place(
    world: World,
    names: list[str],
    place: Mapping[str, Placement],
    default: tuple[float, float, float, float],
    rng: np.random.Generator,
) -> None:
    """Each group's agents in its region, arranged, headed; random ones touching nothing."""
    n = world.n
    lo = np.zeros((n, 2))
    hi = np.zeros((n, 2))
    randomly = np.ones(n, dtype=bool)
    for name in dict.fromkeys(names):
        idx = np.array([i for i, g in enumerate(names) if g == name])
        p = place.get(name, _ANYWHERE)
        x0, y0, x1, y1 = p.region or default
        lo[idx], hi[idx] = (x0, y0), (x1, y1)
        arrange = p.arrange
        if arrange != "random":
            world.pos[idx] = _arranged(arrange, len(idx), (x0, y0, x1, y1))
            randomly[idx] = False
        heading = p.heading
        world.heading[idx] = (
            math.radians(float(heading))
            if heading is not None
            else wrap_angle(rng.uniform(-np.pi, np.pi, size=len(idx)))
        )
    redo = np.flatnonzero(randomly)
    for _ in range(200):
        if len(redo) == 0:
            break
        world.pos[redo] = rng.uniform(lo[redo], hi[redo])
        bad = world._overlapping_bodies()
        redo = bad[randomly[bad]]
        if len(bad) and len(redo) == 0:
            raise RunError(
                "the scenario's grid or line placement puts agents on top of each other "
                "or in an obstacle: give it a larger region"
            )
    else:
        raise RunError(f"cannot place {n} agents without overlap: the regions are too crowded")


def _arranged(arrange: str, k: int, region: tuple[float, float, float, float]) -> np.ndarray:
    """k positions in a region: a grid of cell centres, or evenly along its longer middle."""
    x0, y0, x1, y1 = region
    if arrange == "line":
        t = (np.arange(k) + 0.5) / k
        if x1 - x0 >= y1 - y0:
            return np.column_stack((x0 + t * (x1 - x0), np.full(k, (y0 + y1) / 2)))
        return np.column_stack((np.full(k, (x0 + x1) / 2), y0 + t * (y1 - y0)))
    cols = max(1, math.ceil(math.sqrt(k * (x1 - x0) / max(y1 - y0, 1e-9))))
    rows = math.ceil(k / cols)
    i = np.arange(k)
    return np.column_stack(
        (x0 + (i % cols + 0.5) * (x1 - x0) / cols, y0 + (i // cols + 0.5) * (y1 - y0) / rows)
    )
