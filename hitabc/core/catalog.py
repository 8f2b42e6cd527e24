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
class NumberParam:
    """A numeric parameter of a primitive: its name, the closed range its value must lie in
    (None: unbounded on that side), and the value an omitted argument takes (None: required)."""

    name: str
    low: float | None = None
    high: float | None = None
    default: float | None = None

    def out_of_range(self, value: float) -> str:
        """Why `value` is not allowed ("" when it is)."""
        if self.low is not None and value < self.low:
            return f"at least {self.low:g}"
        if self.high is not None and value > self.high:
            return f"at most {self.high:g}"
        return ""

    def describe(self) -> str:
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        default = "" if self.default is None else f", default {self.default:g}"
        return f"{self.name}: a number in [{lo}, {hi}]{default}"


@dataclass(frozen=True)
class PrimitiveSpec:
    """One primitive: its name, its target parameters, then its numeric parameters (written
    after the targets in a call), and a line of documentation."""

    name: str
    kind: PrimitiveKind
    params: tuple[str, ...] = ()
    doc: str = ""
    units: str = ""
    numbers: tuple[NumberParam, ...] = ()

    @property
    def arity(self) -> int:
        """The number of target parameters (numbers not counted)."""
        return len(self.params)

    @property
    def all_params(self) -> tuple[str, ...]:
        """Every parameter's name in call order: the targets, then the numbers."""
        return self.params + tuple(n.name for n in self.numbers)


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
    PrimitiveSpec(
        "MoveTowardAt",
        PrimitiveKind.ATOMIC,
        ("X",),
        "MoveToward at S times its speed (S from 0 to 1, default 1: MoveToward itself).",
        "",
        (NumberParam("S", low=0.0, high=1.0, default=1.0),),
    ),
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
    PrimitiveSpec(
        "Near",
        PrimitiveKind.FEATURE,
        ("X",),
        "1 when the agent is closer to X than D (DistanceTo(X) < D), else 0.",
        "0 or 1",
        (NumberParam("D", low=0.0, default=5.0),),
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
