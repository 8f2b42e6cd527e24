"""The primitive catalogue: names and signatures of the atomic behaviors and features a
basic agent type may declare. The runtime implements each entry; the validator checks
`agent` declarations against this table (or against one extended by `--primitives`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field


class PrimitiveKind(enum.Enum):
    ATOMIC = "atomic"
    FEATURE = "feature"


@dataclass(frozen=True)
class PrimitiveSpec:
    """One primitive: its name, its target parameters, and a line of documentation."""

    name: str
    kind: PrimitiveKind
    params: tuple[str, ...] = ()
    doc: str = ""
    units: str = ""

    @property
    def arity(self) -> int:
        return len(self.params)


def _atomic(name: str, params: tuple[str, ...], doc: str) -> PrimitiveSpec:
    return PrimitiveSpec(name, PrimitiveKind.ATOMIC, params, doc)


def _feature(name: str, params: tuple[str, ...], doc: str, units: str) -> PrimitiveSpec:
    return PrimitiveSpec(name, PrimitiveKind.FEATURE, params, doc, units)


BUILTIN_PRIMITIVES: tuple[PrimitiveSpec, ...] = (
    # motion
    _atomic("Forward", (), "Move forward one step at full speed."),
    _atomic("Backward", (), "Move backward one step at half speed."),
    _atomic("RotateLeft", (), "Turn counter-clockwise by the turn rate; no translation."),
    _atomic("RotateRight", (), "Turn clockwise by the turn rate; no translation."),
    _atomic("Stop", (), "Stand still."),
    # steering towards targets
    _atomic("TurnToward", ("X",), "Turn in place toward X, at most the turn rate per tick."),
    _atomic("TurnAway", ("X",), "Turn in place to face directly away from X."),
    _atomic("AlignWith", ("X",), "Turn in place toward X's heading."),
    _atomic("MoveToward", ("X",), "Steer toward X and move, avoiding agents ahead."),
    _atomic("Approach", ("X",), "Steer straight toward X and move, without avoidance."),
    _atomic("MoveAway", ("X",), "Steer directly away from X and move, avoiding agents ahead."),
    _atomic(
        "Retreat",
        ("X",),
        "Steer straight away from X and move, without avoidance: the line it draws stays straight.",
    ),
    _atomic(
        "Orbit",
        ("X",),
        "Circle X clockwise at the distance X had when the state was entered, with avoidance.",
    ),
    _atomic(
        "OrbitNeg",
        ("X",),
        "Circle X counter-clockwise at the distance X had when the state was entered.",
    ),
    _atomic("MoveToLine", ("X", "Y"), "Steer to the nearest point of segment XY, avoiding."),
    _atomic("MoveToMidpoint", ("X", "Y"), "Steer to the midpoint of X and Y, avoiding."),
    _atomic(
        "MoveToMidpointOn",
        ("X", "Y", "A", "B"),
        "Steer to the point of segment AB nearest the midpoint of X and Y, avoiding.",
    ),
    _atomic("Associate", ("X",), "Remember X as this agent's associated target."),
    # features
    _feature("DistanceTo", ("X",), "Distance from the agent to X.", "world units, >= 0"),
    _feature(
        "AngleTo",
        ("X",),
        "Signed angle from the agent's heading to the direction of X; positive is left.",
        "degrees, (-180, 180]",
    ),
    _feature(
        "HeadingDiff",
        ("X",),
        "Signed difference of X's heading minus the agent's heading.",
        "degrees, (-180, 180]",
    ),
    _feature(
        "DirectionSimilarity",
        ("A", "B"),
        "Cosine similarity of the vectors from the agent to A and to B.",
        "unitless, [-1, 1]",
    ),
    _feature(
        "DirectionAngle",
        ("A", "B"),
        "Signed angle from the vector agent->A to the vector agent->B; positive is "
        "counter-clockwise (DirectionSimilarity is its cosine, blind to the side).",
        "degrees, (-180, 180]",
    ),
    _feature(
        "Between",
        ("A", "B"),
        "(d(A) - d(B)) / (d(A) + d(B)): zero where the agent is equidistant from A and B.",
        "unitless, [-1, 1]",
    ),
    _feature(
        "DistanceBetween",
        ("A", "B"),
        "Distance from the agent to the nearest point of segment AB.",
        "world units, >= 0",
    ),
    _feature(
        "RelativeDirection",
        ("A", "B", "C"),
        "Signed angle from vector A->B to vector A->C; positive is counter-clockwise.",
        "degrees, (-180, 180]",
    ),
    _feature(
        "Obstacle",
        (),
        "1 when another agent or an obstacle is within the sensing cone ahead, else 0.",
        "0 or 1",
    ),
    _feature(
        "Speed",
        (),
        "How far the agent moved during the last tick (after collisions); 0 before the first.",
        "world units per tick, >= 0",
    ),
)


@dataclass
class Catalog:
    """A lookup of primitives by name; extended by user modules named with `--primitives`."""

    specs: dict[str, PrimitiveSpec] = field(default_factory=dict)

    @classmethod
    def builtin(cls) -> Catalog:
        return cls({p.name: p for p in BUILTIN_PRIMITIVES})

    def get(self, name: str) -> PrimitiveSpec | None:
        return self.specs.get(name)

    def names(self, kind: PrimitiveKind) -> list[str]:
        return sorted(n for n, p in self.specs.items() if p.kind is kind)

    def add(self, spec: PrimitiveSpec) -> None:
        self.specs[spec.name] = spec
