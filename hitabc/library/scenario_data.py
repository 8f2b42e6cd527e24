"""A scenario of a library's `scenarios` section (docs/library-format.md) as a typed,
read-only object of the library (hitabc.library.model.LibraryData.scenarios): the world it
lays out and the test trees that judge a run, built once from JSON that
hitabc.library.scenarios has checked."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, cast

from hitabc.library.base import Frozen, freeze, thaw
from hitabc.library.model import Feature
from hitabc.library.nodes import Const

Box = tuple[float, float, float, float]


def _box(v: Any) -> Box | None:
    return None if v is None else (v[0], v[1], v[2], v[3])


@dataclass(frozen=True, slots=True)
class Field:
    """The world's size and its edges (walled or toroidal)."""

    width: float
    height: float
    edges: str


@dataclass(frozen=True, slots=True)
class MarkerSpot:
    """Where a marker goes: at a point, or at random in a region [x0, y0, x1, y1]."""

    at: tuple[float, float] | None
    region: Box | None


@dataclass(frozen=True, slots=True)
class Obstacle:
    """A circle (center, radius) or a box (region)."""

    kind: str  # circle | box
    center: tuple[float, float] | None = None
    radius: float | None = None
    region: Box | None = None


@dataclass(frozen=True, slots=True)
class Placement:
    """How a group's agents start: how many, in which region, arranged how, headed where
    (degrees; None: at random)."""

    count: int | None
    region: Box | None
    arrange: str  # random | grid | line
    heading: float | None


# -- the test trees: criteria a run is judged by ----------------------------------------------
@dataclass(frozen=True, slots=True)
class CriterionOp:
    """An operator over one or two test values."""

    op: str
    args: tuple[Criterion, ...]


@dataclass(frozen=True, slots=True)
class ControllerFeature:
    """A feature of the entry's controller, bound (a bare feature in a test)."""

    feature: Feature


@dataclass(frozen=True, slots=True)
class InState:
    """all / any / count of a group's members with `state` on their stack."""

    quantifier: str
    group: str
    state: str


@dataclass(frozen=True, slots=True)
class Over:
    """An aggregator of a feature over a group's members."""

    aggregator: str
    group: str
    feature: Feature


@dataclass(frozen=True, slots=True)
class Distance:
    """The largest distance of a group's agents from a marker."""

    group: str
    marker: str


@dataclass(frozen=True, slots=True)
class FormationCriterion:
    """Whether the line from `head` to `tail` is a good formation at `angle` to `goal`."""

    head: str
    tail: str
    goal: str
    angle: float


Criterion = Const | CriterionOp | ControllerFeature | InState | Over | Distance | FormationCriterion


def criterion_from_json(doc: Mapping[str, Any]) -> Criterion:
    """The typed tree of a checked test; deep trees are built without recursion."""
    built: dict[int, Criterion] = {}
    stack: list[tuple[Mapping[str, Any], bool]] = [(doc, False)]
    while stack:
        node, expanded = stack.pop()
        if "op" in node and not expanded:
            stack.append((node, True))
            stack.extend((a, False) for a in node["args"])
        else:
            built[id(node)] = _criterion(node, built)
    return built[id(doc)]


def _criterion(node: Mapping[str, Any], built: Mapping[int, Criterion]) -> Criterion:
    if "op" in node:
        return CriterionOp(node["op"], tuple(built[id(a)] for a in node["args"]))
    if "const" in node:
        return Const(node["const"])
    if "feature" in node:
        return ControllerFeature(Feature.from_json(node["feature"]))
    if "in_state" in node:
        q = node["in_state"]
        return InState(q["quantifier"], q["group"], q["state"])
    if "over" in node:
        o = node["over"]
        return Over(o["aggregator"], o["group"], Feature.from_json(o["feature"]))
    if "distance" in node:
        return Distance(node["distance"]["group"], node["distance"]["marker"])
    f = node["formation"]
    return FormationCriterion(f["head"], f["tail"], f["goal"], f["angle"])


def _criteria(tree: Criterion) -> list[Criterion]:
    out, stack = [], [tree]
    while stack:
        node = stack.pop()
        out.append(node)
        if isinstance(node, CriterionOp):
            stack.extend(reversed(node.args))
    return out


def _obstacle(o: Mapping[str, Any]) -> Obstacle:
    if o["kind"] == "circle":
        return Obstacle("circle", center=(o["center"][0], o["center"][1]), radius=o["radius"])
    return Obstacle("box", region=_box(o["region"]))


def _placement(p: Mapping[str, Any]) -> Placement:
    return Placement(
        p.get("count"), _box(p.get("region")), p.get("arrange") or "random", p.get("heading")
    )


@dataclass(frozen=True, slots=True)
class Scenario:
    """A scenario of the spec (docs/language.md, Scenarios): the entry it runs, the world it
    lays out and the tests that judge a run. `to_json` writes back the JSON it was read
    from (kept, read-only, in `written`)."""

    entry: str
    field: Field | None
    markers: Mapping[str, MarkerSpot]
    obstacles: tuple[Obstacle, ...]
    place: Mapping[str, Placement]
    #: the success test and the ticks it must hold (None: the default)
    success: Criterion | None
    hold: int | None
    failure: Criterion | None
    steps: int | None
    source: str | None
    written: Mapping[str, Frozen]

    @classmethod
    def from_json(cls, doc: Mapping[str, Any]) -> Scenario:
        f, success, failure = doc["field"], doc["success"], doc["failure"]
        return cls(
            entry=doc["entry"],
            field=None if f is None else Field(f["width"], f["height"], f["edges"]),
            markers=MappingProxyType(
                {
                    name: MarkerSpot(
                        None if m.get("at") is None else (m["at"][0], m["at"][1]),
                        _box(m.get("region")),
                    )
                    for name, m in doc["markers"].items()
                }
            ),
            obstacles=tuple(_obstacle(o) for o in doc["obstacles"]),
            place=MappingProxyType({g: _placement(p) for g, p in doc["place"].items()}),
            success=None if success is None else criterion_from_json(success["test"]),
            hold=None if success is None else success.get("hold"),
            failure=None if failure is None else criterion_from_json(failure["test"]),
            steps=doc["steps"],
            source=doc.get("source"),
            written=freeze(dict(doc)),
        )

    def to_json(self) -> dict[str, Any]:
        return cast(dict[str, Any], thaw(self.written))

    def lays_out(self) -> bool:
        """Whether the scenario places anything itself (else the paper's world is built)."""
        return bool(
            self.field
            or self.markers
            or self.obstacles
            or any(
                p.region is not None or p.arrange != "random" or p.heading is not None
                for p in self.place.values()
            )
        )

    def counts(self) -> dict[str, int]:
        """The agent counts its placement names (groups without a count get 1)."""
        return {g: p.count for g, p in self.place.items() if p.count is not None}

    def test_markers(self) -> list[str]:
        """The markers its tests name, in the order they appear."""
        out: list[str] = []
        for tree in (self.success, self.failure):
            for node in _criteria(tree) if tree is not None else ():
                if isinstance(node, Distance):
                    out.append(node.marker)
                elif isinstance(node, FormationCriterion):
                    out.append(node.goal)
        return out

    def first_formation(self) -> FormationCriterion | None:
        """The success test's first formation(...), in reading order."""
        nodes = _criteria(self.success) if self.success is not None else []
        return next((n for n in nodes if isinstance(n, FormationCriterion)), None)
