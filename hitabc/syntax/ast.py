"""AST dataclasses for .hitab files. Every node keeps the span it was parsed from, so later
phases can point at the exact token.

The classes are made by `hitabc.core.records.dataclass`, which gives what
`dataclasses.dataclass` gives them at a tenth of the import time (and `__slots__`); type
checkers see `dataclasses` itself."""

from __future__ import annotations

from typing import TYPE_CHECKING

from hitabc.core.errors import Span

if TYPE_CHECKING:
    from dataclasses import dataclass, field
else:
    from hitabc.core.records import dataclass, field


@dataclass(frozen=True)
class Name:
    text: str
    span: Span

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True)
class Arg:
    """A call argument: positional (`H`) or keyword (`X: H`)."""

    value: Name
    key: Name | None = None

    def __str__(self) -> str:
        return f"{self.key}: {self.value}" if self.key else str(self.value)


@dataclass(frozen=True)
class Call:
    """`Name` or `Name(args)`: a reference to a behavior, feature or primitive."""

    name: Name
    args: tuple[Arg, ...]
    span: Span
    has_parens: bool = False

    def __str__(self) -> str:
        if not self.args and not self.has_parens:
            return self.name.text
        return f"{self.name}({', '.join(str(a) for a in self.args)})"


# ---- conditions ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Number:
    value: float
    span: Span


@dataclass(frozen=True)
class FeatureRef:
    call: Call
    span: Span


@dataclass(frozen=True)
class Unary:
    op: str  # "-" or "not"
    operand: Expr
    span: Span


@dataclass(frozen=True)
class Binary:
    op: str  # + - * / < <= > >= == != and or
    left: Expr
    right: Expr
    span: Span


@dataclass(frozen=True)
class InState:
    """`all G in state S`, `any G in state S`, `count G in state S` (scenario tests)."""

    quantifier: str  # all | any | count
    group: Name
    state: Name
    span: Span


@dataclass(frozen=True)
class OverGroup:
    """`Max(DistanceTo(Goal) over Scout)`: an agent feature aggregated over a group."""

    aggregator: Name
    feature: Call
    group: Name
    span: Span


@dataclass(frozen=True)
class DistanceTest:
    """`distance(Scout, Outpost)`: the largest distance from an agent of a group to a marker."""

    group: Name
    marker: Name
    span: Span


@dataclass(frozen=True)
class FormationTest:
    """`formation(Head, Tail, Goal, 180)`: 1 when the line Head..Tail is formed toward Goal
    at that angle (docs/metrics.md), else 0."""

    head: Name
    tail: Name
    goal: Name
    angle: float
    span: Span


Expr = Number | FeatureRef | Unary | Binary | InState | OverGroup | DistanceTest | FormationTest


def lead_word(expr: Expr) -> str:
    """The first word of an expression as written (operators' keywords aside)."""
    while isinstance(expr, (Binary, Unary)):
        expr = expr.left if isinstance(expr, Binary) else expr.operand
    if isinstance(expr, Number):
        return f"{expr.value:g}"
    if isinstance(expr, FeatureRef):
        return expr.call.name.text
    if isinstance(expr, InState):
        return expr.quantifier
    if isinstance(expr, OverGroup):
        return expr.aggregator.text
    if isinstance(expr, DistanceTest):
        return expr.group.text
    return expr.head.text


# ---- declarations -------------------------------------------------------------------------


@dataclass(frozen=True)
class Use:
    path: str
    span: Span


@dataclass(frozen=True)
class PrimDecl:
    kind: str  # "atomic" | "feature"
    name: Name
    params: tuple[Name, ...]
    span: Span


@dataclass(frozen=True)
class AgentDecl:
    name: Name
    primitives: tuple[PrimDecl, ...]
    span: Span
    #: `agent X extends Y`: the agent type whose primitives X inherits
    parent: Name | None = None


@dataclass(frozen=True)
class TargetExpr:
    """marker "X" | self | associated | closest/second_closest(group n | my group | parent)."""

    kind: str  # marker | self | associated | closest
    span: Span
    marker: str = ""
    rank: int = 1
    scope: str = ""  # group | mine | parent | grandparent
    group: Name | int | None = None
    group_span: Span | None = None

    def __str__(self) -> str:
        if self.kind == "marker":
            return f'marker "{self.marker}"'
        if self.kind in ("self", "associated"):
            return self.kind
        word = "closest" if self.rank == 1 else "second_closest"
        inner = {"mine": "my group", "parent": "parent", "grandparent": "grandparent"}.get(
            self.scope, f"group {self.group}"
        )
        return f"{word}({inner})"


@dataclass(frozen=True)
class TargetDecl:
    name: Name
    expr: TargetExpr
    span: Span


@dataclass(frozen=True)
class StateDecl:
    label: Name
    call: Call
    span: Span


@dataclass(frozen=True)
class Rule:
    source: Name
    target: Name
    condition: Expr | None
    span: Span


@dataclass(frozen=True)
class ReadsDecl:
    """`reads S1, S2: F1, F2`: the transitions out of those states are learned from those
    features only (each one of the behavior's `features`)."""

    states: tuple[Name, ...]
    features: tuple[Call, ...]
    span: Span


@dataclass(frozen=True)
class LearnerDecl:
    """`learner tree(prune: 0.25)`: how this behavior's transitions are learned (one option
    of one learner)."""

    learner: Name
    option: Name
    value: float
    span: Span


@dataclass(frozen=True)
class BehaviorDecl:
    name: Name
    params: tuple[Name, ...]
    owner: Name  # agent type or controller it runs on
    states: tuple[StateDecl, ...]
    features: tuple[Call, ...]
    start: Name | None
    rules: tuple[Rule, ...]
    span: Span
    has_transitions: bool = False
    reads: tuple[ReadsDecl, ...] = ()
    learners: tuple[LearnerDecl, ...] = ()
    #: every owner after `for`, `owner` first: several controllers may share a behavior
    owners: tuple[Name, ...] = ()

    def all_owners(self) -> tuple[Name, ...]:
        return self.owners or (self.owner,)


@dataclass(frozen=True)
class TransitionsFor:
    """`transitions for B { ... }`: authored transitions attached to a behavior declared
    elsewhere, so a trainer's script can live apart from the behavior library."""

    name: Name
    rules: tuple[Rule, ...]
    span: Span


@dataclass(frozen=True)
class AliasDecl:
    name: Name
    params: tuple[Name, ...]
    call: Call
    span: Span


@dataclass(frozen=True)
class GroupDecl:
    index: int
    name: Name
    type: Name
    span: Span


@dataclass(frozen=True)
class ControllerDecl:
    name: Name
    groups: tuple[GroupDecl, ...]
    span: Span


@dataclass(frozen=True)
class Member:
    call: Call | None  # None: continuation `_`
    span: Span
    #: `Group: Behavior`: the member of the group of that name in each controller
    group: Name | None = None


@dataclass(frozen=True)
class Requirement:
    group: Name
    param: Name
    target: Name
    span: Span


@dataclass(frozen=True)
class JointDecl:
    name: Name
    params: tuple[Name, ...]
    controller: Name
    members: tuple[Member, ...]
    requires: tuple[Requirement, ...]
    span: Span
    #: every controller after `on`, `controller` first
    controllers: tuple[Name, ...] = ()

    def all_controllers(self) -> tuple[Name, ...]:
        return self.controllers or (self.controller,)

    @property
    def named(self) -> bool:
        """Members given by group name (`Guards: Orbit(Camp)`) rather than by position."""
        return any(m.group is not None for m in self.members)


@dataclass(frozen=True)
class GroupScope:
    kind: str  # index | name | all
    span: Span
    index: int = -1
    name: str = ""

    def __str__(self) -> str:
        return {"index": str(self.index), "name": self.name}.get(self.kind, "all")


@dataclass(frozen=True)
class GroupFeatureDecl:
    name: Name
    params: tuple[Name, ...]
    controller: Name
    scope: GroupScope
    aggregator: Name
    feature: Call
    span: Span
    #: every controller after `on`, `controller` first
    controllers: tuple[Name, ...] = ()

    def all_controllers(self) -> tuple[Name, ...]:
        return self.controllers or (self.controller,)


# ---- scenarios ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Point:
    x: float
    y: float
    span: Span


@dataclass(frozen=True)
class Region:
    """`(x0, y0) to (x1, y1)`: an axis-aligned rectangle, corners in either order."""

    a: Point
    b: Point
    span: Span

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        return (
            min(self.a.x, self.b.x),
            min(self.a.y, self.b.y),
            max(self.a.x, self.b.x),
            max(self.a.y, self.b.y),
        )


@dataclass(frozen=True)
class FieldDecl:
    width: float
    height: float
    edges: str  # walled | toroidal
    span: Span


@dataclass(frozen=True)
class MarkerDecl:
    """`marker Goal at (x, y)`, or `marker Goal in (x0, y0) to (x1, y1)` (random per seed)."""

    name: Name
    at: Point | None
    region: Region | None
    span: Span


@dataclass(frozen=True)
class ObstacleDecl:
    kind: str  # circle | box
    span: Span
    center: Point | None = None
    radius: float = 0.0
    region: Region | None = None


@dataclass(frozen=True)
class PlaceDecl:
    """`place Mid 5 in (x0, y0) to (x1, y1) grid heading 90`."""

    group: Name
    count: int | None
    region: Region | None
    arrange: str  # random | grid | line
    heading: float | None  # degrees; None: random
    span: Span


@dataclass(frozen=True)
class TestDecl:
    expr: Expr
    hold: int | None
    span: Span


@dataclass(frozen=True)
class ScenarioDecl:
    name: Name
    entry: Name | None
    field: FieldDecl | None
    markers: tuple[MarkerDecl, ...]
    obstacles: tuple[ObstacleDecl, ...]
    places: tuple[PlaceDecl, ...]
    success: TestDecl | None
    failure: TestDecl | None
    steps: int | None
    span: Span
    #: every line as (keyword, span, its first word), in order, for duplicates of the
    #: one-off lines
    lines: tuple[tuple[str, Span, str], ...] = ()
    #: `entry B on C`: the controller a behavior shared by several runs on
    entry_owner: Name | None = None


Decl = (
    ScenarioDecl
    | AgentDecl
    | TargetDecl
    | BehaviorDecl
    | AliasDecl
    | ControllerDecl
    | JointDecl
    | GroupFeatureDecl
    | TransitionsFor
)


@dataclass
class SourceFile:
    """One parsed .hitab file."""

    path: str
    version: int
    version_span: Span
    uses: list[Use] = field(default_factory=list)
    decls: list[Decl] = field(default_factory=list)
