"""Setting up a run: the agents and virtual controllers a library's entry behavior needs,
placed at random in a field sized for their number, with the markers its targets name."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hitabc.core.errors import RunError
from hitabc.core.limits import whole_number
from hitabc.library.scenario_data import Scenario as ScenarioDecl
from hitabc.runtime.program import Instance, RuntimeProgram
from hitabc.runtime.world import World, WorldParams

#: Start area per agent at default density (world units squared): agents start scattered
#: over the environment, about 20 units apart, as in the paper's Figure 4. (Decision: a dense
#: start, a few units apart, makes the Mids crowd the Head before any line exists; runs and
#: evaluations take --area-per-agent to test it.)
AREA_PER_AGENT = 400.0
#: Smallest field side, and field side per agent of one team (a line needs room).
MIN_SIDE = 100.0
LINE_ROOM = 12.0
#: Smallest side of the square the agents start in.
MIN_START = 33.0


@dataclass
class Hierarchy:
    """Virtual controllers: their type, parent controller and group within the parent."""

    ctl_type: list[str] = field(default_factory=list)
    ctl_parent: list[int] = field(default_factory=list)
    ctl_group: list[int] = field(default_factory=list)

    @property
    def n(self) -> int:
        return len(self.ctl_type)

    def add(self, type_: str, parent: int, group: int) -> int:
        self.ctl_type.append(type_)
        self.ctl_parent.append(parent)
        self.ctl_group.append(group)
        return self.n - 1


@dataclass
class Scenario:
    world: World
    hierarchy: Hierarchy
    entry: Instance
    #: per agent: index into program.agent_types
    type_names: list[str]

    def __post_init__(self) -> None:
        # The world's agents find the agents of their controller's siblings through it.
        self.world.ctl_parent = np.asarray(self.hierarchy.ctl_parent, dtype=np.int64)


def parse_counts(text: str) -> dict[str, int]:
    """'Head=1,Tail=1,Mid=10' -> {'Head': 1, 'Tail': 1, 'Mid': 10}; a bare '12' -> {'*': 12}."""
    out: dict[str, int] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, eq, value = part.partition("=")
        if not eq:
            name, value = "*", name
        # 1e25 too: a count refused by the maximum of agents, not as a typo.
        count = whole_number(value.strip().removeprefix("-"))
        if count is None:
            raise RunError(f"agent count '{part}': '{value}' is not a whole number")
        if value.strip().startswith("-") and count:
            raise RunError(f"agent count '{part}' is negative")
        out[name.strip()] = count
    return out


def build_scenario(
    program: RuntimeProgram,
    entry_name: str,
    counts: dict[str, int],
    rng: np.random.Generator,
    teams: int = 1,
    params: WorldParams | None = None,
    spacing: float | None = None,
    scenario: ScenarioDecl | None = None,
) -> Scenario:
    """The world of one run. Without a scenario (or with one that lays nothing out), the
    paper's: agents scattered at random in the middle of a field sized for them, every
    marker at its centre. A scenario's field, markers, obstacles and placement replace
    those parts; `counts` (from --agents) override its counts."""
    if scenario is not None:
        counts = {**scenario.counts(), **counts}
    entry = program.entry(entry_name)
    hierarchy = Hierarchy()
    agents = _agent_rows(program, entry, counts, teams, hierarchy)
    if scenario is not None and scenario.lays_out():
        from hitabc.runtime.layout import laid_out

        return laid_out(program, entry, hierarchy, agents, rng, teams, params, spacing, scenario)
    return _paper_world(program, entry, hierarchy, agents, rng, teams, params, spacing)


def _agent_rows(
    program: RuntimeProgram,
    entry: Instance,
    counts: dict[str, int],
    teams: int,
    hierarchy: Hierarchy,
) -> list[tuple[str, int, int]]:
    """Every agent of the run as (type, controller, group), the controllers made on the way."""
    agents: list[tuple[str, int, int]] = []  # (type, controller, group)
    if entry.owner_kind == "agent":
        n = counts.get("*", counts.get(entry.owner, 1))
        agents = [(entry.owner, -1, -1)] * (n * teams)
    else:
        known = _group_names(program, entry.owner)
        unknown = sorted(set(counts) - known - {"*"})
        if unknown:
            raise RunError(
                f"'{unknown[0]}' is not a group of controller '{entry.owner}' "
                f"or its subordinates; groups are: {', '.join(sorted(known))}"
            )
        for _ in range(teams):
            _add_controller(program, entry.owner, -1, -1, counts, hierarchy, agents)
    if not agents:
        raise RunError("the run has no agents")
    return agents


def _paper_world(
    program: RuntimeProgram,
    entry: Instance,
    hierarchy: Hierarchy,
    agents: list[tuple[str, int, int]],
    rng: np.random.Generator,
    teams: int,
    params: WorldParams | None,
    spacing: float | None,
) -> Scenario:
    """The paper's world: agents scattered at random in the middle of the field."""
    type_names = [a[0] for a in agents]
    n = len(agents)
    # Agents start at the default density in the middle third of the field, the goal at its
    # centre; the field leaves room on every side for one team's line to stretch out.
    team = n // max(teams, 1)
    inner = math.sqrt(n * (spacing or AREA_PER_AGENT))
    side = max(MIN_SIDE, 3.0 * inner, LINE_ROOM * team)
    base = params or WorldParams()
    params = WorldParams(**{**base.__dict__, "width": side, "height": side})
    markers = {
        t.name: (side / 2, side / 2)
        for t in program.library.targets.values()
        if t.kind == "marker" and t.name is not None
    }
    types = sorted(set(type_names))
    counts_per_type = [type_names.count(t) for t in types]
    start = max(MIN_START, inner)
    world = World.scatter(
        counts_per_type, rng, WorldParams(**{**base.__dict__, "width": start, "height": start})
    )
    world.pos += (side - start) / 2.0
    world.params = params
    world.markers = dict(markers)
    world.invalidate()
    # scatter orders agents by type; map our (type, controller, group) rows onto that order
    order = sorted(range(n), key=lambda i: (types.index(type_names[i]), i))
    world.controller[:] = [agents[i][1] for i in order]
    world.group[:] = [agents[i][2] for i in order]
    return Scenario(world, hierarchy, entry, [type_names[i] for i in order])


def _group_names(program: RuntimeProgram, ctl: str, seen: frozenset[str] = frozenset()) -> set[str]:
    out: set[str] = set()
    for g in program.controllers[ctl].groups:
        out.add(g.name)
        if g.type_kind == "controller" and g.type not in seen:
            out |= _group_names(program, g.type, seen | {ctl})
    return out


def _add_controller(
    program: RuntimeProgram,
    ctl: str,
    parent: int,
    group: int,
    counts: dict[str, int],
    hierarchy: Hierarchy,
    agents: list[tuple[str, int, int]],
) -> None:
    cid = hierarchy.add(ctl, parent, group)
    for g in program.controllers[ctl].groups:
        count = counts.get(g.name, 1)
        for _ in range(count):
            if g.type_kind == "agent":
                agents.append((g.type, cid, g.index))
            else:
                _add_controller(program, g.type, cid, g.index, counts, hierarchy, agents)
