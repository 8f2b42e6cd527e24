"""The 2D world as arrays of agents: positions, headings, hierarchy membership and
associations, with one vectorised motion step and a per-tick neighbour cache."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from hitabc.core.errors import RunError
from hitabc.runtime.contacts import (
    GOLDEN_ANGLE,
    PUSH_MARGIN,
    resolve_collisions,
)
from hitabc.runtime.contacts import REVERT_ROUNDS as REVERT_ROUNDS  # re-exported
from hitabc.runtime.spatial import TIE_DECIMALS as TIE_DECIMALS  # re-exported
from hitabc.runtime.spatial import (
    PointIndex,
    grid_knn,
    nearest_by_index,
    query_order,
)
from hitabc.runtime.spatial import take_rows as take_rows  # re-exported

#: Centre distance, in radii, within which a steering agent slides along its nearest agent
#: instead of pressing into it.
CONTACT = 2.2


@dataclass(frozen=True)
class WorldParams:
    """Physical constants of the world. Angles are stored in radians."""

    width: float = 100.0
    height: float = 100.0
    speed: float = 0.5
    turn_rate: float = math.radians(15.0)
    radius: float = 0.5
    sense_range: float = 3.0
    sense_cone: float = math.radians(45.0)
    #: Largest deflection, at contact, that avoidance adds to a steering direction.
    avoid_gain: float = math.radians(90.0)
    #: Agents standing still are not pushed by agents moving into them (robots brake).
    hold_ground: bool = True
    #: A steering action toward a point (not an agent's body) stops this close to it.
    arrive_tolerance: float = 0.1
    #: MoveToMidpoint stops this close to its midpoint: agents spacing a line settle finer
    #: than agents arriving somewhere, or the spacing errors add up along a long line.
    midpoint_tolerance: float = 0.002
    #: MoveToMidpoint backs straight up, without turning round, to a midpoint behind it
    #: (bearing beyond 90 degrees) closer than this.
    shuffle_reach: float = 1.0
    #: MoveToLine keeps its goal this far from both ends of the segment (a body diameter),
    #: so agents gather between the endpoint agents rather than against them.
    line_clearance: float = 1.0
    #: Steering moves at full speed only while the heading error is below this.
    facing_tolerance: float = math.radians(45.0)
    #: Relaxation passes of the collision resolver per tick (it stops early when clean).
    collision_passes: int = 1
    #: Orbit and OrbitNeg go round their centre at most this angle a tick (slower than full
    #: speed within 0.5 / orbit_step of it), so that a window of a few degrees in which a
    #: controller stops the circling is never stepped over.
    orbit_step: float = math.radians(2.0)
    #: The field's edges wrap round (a scenario's `field W x H toroidal`): an agent leaving
    #: one edge comes back at the opposite one. Targets are sensed the short way round (the
    #: resolver gives each the image nearest the agent, runtime/targets.py); collisions and
    #: the obstacle sensing of steering do not wrap.
    toroidal: bool = False


def row_dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """np.einsum("ij,ij->i", u, v) for (n, 2) arrays, bit for bit, at a third of the cost
    (15 against 43 us for 10k rows): einsum sums the products onto a 0.0 accumulator, in
    column order, so (0.0 + u0 v0) + u1 v1 is the same sum; the 0.0 is what turns a -0.0
    first product into +0.0, as einsum does."""
    out = u[:, 0] * v[:, 0]
    out += 0.0
    out += u[:, 1] * v[:, 1]
    return out


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap radians into (-pi, pi]: pi - np.mod(pi - a, 2 pi), bit for bit."""
    return np.pi - _mod_two_pi(np.pi - a)


def _mod_two_pi(u: np.ndarray) -> np.ndarray:
    """np.mod(u, 2 pi), bit for bit, without np.mod's slow general path (130 us for 10k
    values; this is a sixth) for the usual -2 pi < u < 4 pi. There numpy's exact fmod
    step gives u, or u - 2 pi (exact, by Sterbenz) from 2 pi up; a negative remainder then
    gets 2 pi added, and a zero one is +0.0. Adding and subtracting 0.0 or 2 pi (the masks
    times 2 pi) does the same; other values (large, inf, NaN) still go through np.mod."""
    two_pi = 2.0 * np.pi
    u = np.asarray(u, dtype=np.float64)
    out = (u + two_pi * (u < 0.0)) - two_pi * (u >= two_pi)
    odd = ~((u > -two_pi) & (u < 2.0 * two_pi))
    if odd.any():
        out[odd] = np.mod(u[odd], two_pi)
    return out


def _empty_obstacles() -> np.ndarray:
    return np.zeros((0, 3))


def _empty_boxes() -> np.ndarray:
    return np.zeros((0, 4))


@dataclass(eq=False)
class World:
    """Struct-of-arrays state of N agents; every per-agent array has length N."""

    pos: np.ndarray
    heading: np.ndarray
    agent_type: np.ndarray
    controller: np.ndarray
    group: np.ndarray
    assoc_agent: np.ndarray
    assoc_point: np.ndarray
    assoc_valid: np.ndarray
    memory: np.ndarray
    params: WorldParams = field(default_factory=WorldParams)
    markers: dict[str, tuple[float, float]] = field(default_factory=dict)
    obstacles: np.ndarray = field(default_factory=_empty_obstacles)
    #: Axis-aligned boxes agents cannot enter, one row (x0, y0, x1, y1) each.
    boxes: np.ndarray = field(default_factory=_empty_boxes)
    #: Incremented by every motion step; caches (here and in resolvers) key on it.
    tick: int = 0
    _tree: PointIndex | None = field(default=None, init=False, repr=False)
    _knn: tuple[np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)
    _knn_k: int = field(default=2, init=False, repr=False)
    #: The spatial order the shared query asks the agents in, and the tick it was made.
    _knn_order: tuple[int, np.ndarray] | None = field(default=None, init=False, repr=False)
    _nn: tuple[object, np.ndarray, np.ndarray] | None = field(default=None, init=False, repr=False)
    #: Which agents were commanded to move this tick (collisions push them, not the others).
    _moving: np.ndarray = field(
        default_factory=lambda: np.zeros(0, dtype=bool), init=False, repr=False
    )
    #: Positions at the start of the last tick (None before the first), for `Speed`.
    prev_pos: np.ndarray | None = field(default=None, init=False, repr=False)
    #: Batched episodes (runtime/batch.py): per agent, the episode it belongs to; None for a
    #: world of one episode. Agents of different episodes never find, touch or push each
    #: other: spatial searches lift each episode along a third axis (see lifted).
    episode: np.ndarray | None = field(default=None, repr=False)
    #: Per agent, the upper clamp (width - radius, height - radius) of its episode's field,
    #: as an (N, 2) array; None: the params' field for every agent.
    field_hi: np.ndarray | None = field(default=None, repr=False)
    #: Per agent, where each marker of its episode is ((N, 2) per name); None: `markers`.
    agent_markers: dict[str, np.ndarray] | None = field(default=None, repr=False)
    #: Per virtual controller, its parent controller (-1: a top one); None: no hierarchy
    #: known. The `grandparent` target scope reads it (set with the run's hierarchy).
    ctl_parent: np.ndarray | None = field(default=None, repr=False)

    # -- construction -------------------------------------------------------------------

    @classmethod
    def from_arrays(
        cls,
        pos: np.ndarray,
        heading: np.ndarray | None = None,
        agent_type: np.ndarray | None = None,
        controller: np.ndarray | None = None,
        group: np.ndarray | None = None,
        params: WorldParams | None = None,
        markers: Mapping[str, tuple[float, float]] | None = None,
        obstacles: np.ndarray | None = None,
    ) -> World:
        """A world from positions; unspecified arrays get neutral values (no hierarchy)."""
        pos = np.array(pos, dtype=np.float64).reshape(-1, 2)
        n = len(pos)

        def ints(a: np.ndarray | None, default: int) -> np.ndarray:
            return np.full(n, default, dtype=np.int64) if a is None else np.array(a, np.int64)

        obst = _empty_obstacles() if obstacles is None else np.array(obstacles, np.float64)
        return cls(
            pos=pos,
            heading=np.zeros(n) if heading is None else np.array(heading, dtype=np.float64),
            agent_type=ints(agent_type, 0),
            controller=ints(controller, -1),
            group=ints(group, -1),
            assoc_agent=np.full(n, -1, dtype=np.int64),
            assoc_point=np.zeros((n, 2)),
            assoc_valid=np.zeros(n, dtype=bool),
            memory=np.zeros(n),
            params=params or WorldParams(),
            markers={k: (float(v[0]), float(v[1])) for k, v in (markers or {}).items()},
            obstacles=obst.reshape(-1, 3),
        )

    @classmethod
    def scatter(
        cls,
        counts_per_type: Sequence[int],
        rng: np.random.Generator,
        params: WorldParams | None = None,
        margin: float = 1.0,
        markers: Mapping[str, tuple[float, float]] | None = None,
        obstacles: np.ndarray | None = None,
        max_rounds: int = 200,
    ) -> World:
        """Agents of type t (counts_per_type[t] of them) placed uniformly at random, at least
        `margin` from the field edges, touching neither each other nor obstacles."""
        params = params or WorldParams()
        n = int(sum(counts_per_type))
        agent_type = np.repeat(np.arange(len(counts_per_type)), counts_per_type)
        world = cls.from_arrays(
            np.zeros((n, 2)),
            agent_type=agent_type,
            params=params,
            markers=markers,
            obstacles=obstacles,
        )
        lo = np.array([margin + params.radius] * 2)
        hi = np.array([params.width, params.height]) - lo
        if np.any(hi < lo):
            raise RunError(f"field {params.width} x {params.height} too small for margin {margin}")
        redo = np.arange(n)
        for _ in range(max_rounds):
            world.pos[redo] = rng.uniform(lo, hi, size=(len(redo), 2))
            redo = world._overlapping_bodies()
            if len(redo) == 0:
                break
        else:
            raise RunError(f"cannot place {n} agents without overlap: the field is too crowded")
        world.heading[:] = wrap_angle(rng.uniform(-np.pi, np.pi, size=n))
        return world

    def _overlapping_bodies(self) -> np.ndarray:
        """Indices to re-place: the higher index of each touching pair, and agents in obstacles."""
        r = self.params.radius
        pairs = cKDTree(self.pos).query_pairs(2.0 * r, output_type="ndarray")
        bad = np.zeros(self.n, dtype=bool)
        if len(pairs):
            bad[pairs.max(axis=1)] = True
        if len(self.obstacles):
            d = np.hypot(*(self.pos[:, None, :] - self.obstacles[None, :, :2]).transpose(2, 0, 1))
            bad |= np.any(d <= self.obstacles[None, :, 2] + r, axis=1)
        if len(self.boxes):
            bad |= np.any(box_distance(self.pos, self.boxes)[0] <= r, axis=1)
        return np.flatnonzero(bad)

    @property
    def n(self) -> int:
        return len(self.pos)

    # -- neighbour cache ----------------------------------------------------------------

    def invalidate(self) -> None:
        """Drop per-tick caches; call after changing `pos` or hierarchy arrays by hand."""
        self._tree = None
        self._knn = None
        self.tick += 1

    def tree(self) -> PointIndex:
        """The neighbour index of all agent positions (lifted: see `lifted`), made at most
        once per tick."""
        if self._tree is None:
            self._tree = PointIndex(self.lifted(self.pos))
        return self._tree

    @property
    def lift(self) -> float:
        """The separation of episodes along the third axis: far beyond any distance within
        one field (searches bounded by half of it never cross episodes)."""
        return max(1e6, 1e3 * float(np.hypot(self.params.width, self.params.height)))

    def lifted(self, pos: np.ndarray) -> np.ndarray:
        """Positions as the spatial searches see them: as they are in a world of one episode,
        with a third coordinate episode * lift in a batched world. Within an episode that
        coordinate is equal, so distances are the same bit for bit (the squared differences
        summed, plus 0.0)."""
        if self.episode is None:
            return pos
        return np.column_stack((pos, self.episode * self.lift))

    @property
    def search_bound(self) -> float:
        """Upper bound of neighbour searches: none in one episode, half the lift in a batch."""
        return np.inf if self.episode is None else self.lift / 2.0

    def want_neighbours(self, k: int) -> None:
        """Declare that up to k nearest agents (self included) will be asked for, so the one
        shared query per tick fetches enough columns for every user."""
        if k > self._knn_k:
            self._knn_k = k
            self._knn = None

    def neighbours(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        """(index (N, k), distance (N, k)): each agent's k nearest agents, self included, by
        distance then lower index; missing columns are index -1, distance inf."""
        if k > self._knn_k:
            self.want_neighbours(k)
        if self._knn is None:
            self._knn = self._query_neighbours(self._knn_k)
        index, dist = self._knn
        return index[:, :k], dist[:, :k]

    def _query_neighbours(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        found = grid_knn(self.pos, k, key=self.episode)
        if found is not None:  # a world of KERNEL_MIN_AGENTS or more, not piled up
            return found
        tree = self.tree()
        return nearest_by_index(
            tree, tree.data, k, bound=self.search_bound, order=self._query_order()
        )

    def _query_order(self) -> np.ndarray | None:
        self._knn_order = query_order(self._knn_order, self.pos, self.tick)
        return None if self._knn_order is None else self._knn_order[1]

    def nearest_neighbour(self) -> tuple[np.ndarray, np.ndarray]:
        """(index (N,), distance (N,)) of each agent's nearest other agent; -1 and inf when
        alone. One k-d tree query per tick serves every caller."""
        index, dist = self.neighbours(2)
        # Every steering agent asks several times a tick: keep the answer while the shared
        # query it was read from is the current one.
        if self._nn is not None and self._nn[0] is self._knn:
            return self._nn[1], self._nn[2]
        # Self is normally column 0; a body exactly on top of a lower-indexed one is not.
        first_is_self = index[:, 0] == np.arange(self.n)
        nn = np.where(first_is_self, index[:, 1], index[:, 0])
        nd = np.where(first_is_self, dist[:, 1], dist[:, 0])
        self._nn = (self._knn, nn, nd)
        return nn, nd

    # -- motion -------------------------------------------------------------------------

    def step_motion(self, speed_cmd: np.ndarray, turn_cmd: np.ndarray) -> None:
        """Advance every agent one tick: turn (clipped to the turn rate), then move along the
        new heading (speed clipped to +-speed), stay in the field, and separate overlaps."""
        speed, heading, pos = self._moved(speed_cmd, turn_cmd)
        before = self.pos.copy()
        self._moving = speed != 0.0
        # In place, so arrays handed out earlier (world.pos) stay this world's arrays.
        self.heading[:] = heading
        self.pos[:] = pos
        self.invalidate()
        resolve_collisions(self, before)
        self.prev_pos = before

    def _moved(
        self, speed_cmd: np.ndarray, turn_cmd: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(clipped speed, new heading, new position kept in bounds) before collisions."""
        p = self.params
        turn = np.clip(np.asarray(turn_cmd, dtype=np.float64), -p.turn_rate, p.turn_rate)
        speed = np.clip(np.asarray(speed_cmd, dtype=np.float64), -p.speed, p.speed)
        heading = wrap_angle(self.heading + turn)
        pos = self.pos + speed[:, None] * np.column_stack((np.cos(heading), np.sin(heading)))
        self._keep_in_bounds(pos)
        return speed, heading, pos

    def _keep_in_bounds(self, pos: np.ndarray | None = None) -> None:
        pos = self.pos if pos is None else pos
        self._push_out_of_obstacles(pos)
        self._clamp_to_field(pos)

    def _clamp_to_field(self, pos: np.ndarray) -> None:
        if self.params.toroidal:
            np.mod(pos[:, 0], self.params.width, out=pos[:, 0])
            np.mod(pos[:, 1], self.params.height, out=pos[:, 1])
            return
        r = self.params.radius
        if self.field_hi is not None:
            np.clip(pos[:, 0], r, self.field_hi[:, 0], out=pos[:, 0])
            np.clip(pos[:, 1], r, self.field_hi[:, 1], out=pos[:, 1])
            return
        np.clip(pos[:, 0], r, self.params.width - r, out=pos[:, 0])
        np.clip(pos[:, 1], r, self.params.height - r, out=pos[:, 1])

    def _push_out_of_obstacles(self, pos: np.ndarray) -> None:
        """Agents inside an obstacle circle move radially onto its rim (O(N * M)); agents
        in a box, out by its nearest side."""
        if len(self.boxes):
            self._push_out_of_boxes(pos)
        if len(self.obstacles) == 0:
            return
        r = self.params.radius
        for cx, cy, cr in self.obstacles:
            d = pos - (cx, cy)
            dist = np.hypot(d[:, 0], d[:, 1])
            inside = np.flatnonzero(dist < cr + r)
            if len(inside) == 0:
                continue
            di, ri = d[inside], dist[inside]
            zero = ri == 0.0
            a = inside[zero] * GOLDEN_ANGLE
            di[zero] = np.column_stack((np.cos(a), np.sin(a)))
            ri[zero] = 1.0
            pos[inside] = (cx, cy) + di * ((cr + (1.0 + PUSH_MARGIN) * r) / ri)[:, None]

    def _push_out_of_boxes(self, pos: np.ndarray) -> None:
        r = (1.0 + PUSH_MARGIN) * self.params.radius
        for x0, y0, x1, y1 in self.boxes:
            inside = np.flatnonzero(
                (pos[:, 0] > x0 - r)
                & (pos[:, 0] < x1 + r)
                & (pos[:, 1] > y0 - r)
                & (pos[:, 1] < y1 + r)
            )
            if len(inside) == 0:
                continue
            p = pos[inside]
            near = np.column_stack((np.clip(p[:, 0], x0, x1), np.clip(p[:, 1], y0, y1)))
            d = p - near
            dist = np.hypot(d[:, 0], d[:, 1])
            # Outside the box but within a radius of it: out along the line to its nearest
            # point; centre inside the box: out through the nearest side.
            out = (dist > 0.0) & (dist < self.params.radius)
            if np.any(out):
                k = inside[out]
                pos[k] = near[out] + d[out] * (r / dist[out])[:, None]
            deep = dist == 0.0
            if np.any(deep):
                k = inside[deep]
                q = pos[k]
                gaps = np.column_stack((q[:, 0] - x0, x1 - q[:, 0], q[:, 1] - y0, y1 - q[:, 1]))
                side = np.argmin(gaps, axis=1)
                q[side == 0, 0] = x0 - r
                q[side == 1, 0] = x1 + r
                q[side == 2, 1] = y0 - r
                q[side == 3, 1] = y1 + r
                pos[k] = q


def box_distance(p: np.ndarray, boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(distance (N, M) from each point to each box's surface, 0 inside; the nearest
    points (N, M, 2))."""
    lo, hi = boxes[None, :, :2], boxes[None, :, 2:]
    near = np.clip(p[:, None, :], lo, hi)
    d = p[:, None, :] - near
    return np.hypot(d[..., 0], d[..., 1]), near
