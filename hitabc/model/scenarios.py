"""Validation of `scenario` declarations: the entry, the field and what lies in it, the
placement of every group, and the success and failure tests (docs/language.md, Scenarios)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

from hitabc.core.errors import Span
from hitabc.core.names import did_you_mean
from hitabc.core.vocabulary import AGGREGATORS, DONE, START
from hitabc.syntax import ast

if TYPE_CHECKING:
    from hitabc.model.validate import Validator

#: Largest field side and largest count of one placement (a run must stay runnable).
MAX_SIDE = 1.0e6
MAX_PLACE = 1_000_000
ONE_OFF_LINES = ("entry", "field", "success", "failure", "steps")


def scenario_groups(v: Validator, entry: str, owner: str | None = None) -> dict[str, str]:
    """Group name -> its type (agent type or controller), over the entry's controller (the
    entry's first owner unless given) and every sub-controller below it; for a behavior of
    basic agents, its type -> itself."""
    owner = owner or v.p.behavior_owner(entry)
    if owner is None:
        return {}
    if v.p.owner_kind(owner) == "agent":
        return {owner: owner}
    out: dict[str, str] = {}
    todo, seen = [owner], set()
    while todo:
        ctl = todo.pop()
        if ctl in seen or ctl not in v.p.controllers:
            continue
        seen.add(ctl)
        for g in v.p.controllers[ctl].groups:
            out.setdefault(g.name.text, g.type.text)
            if g.type.text in v.p.controllers:
                todo.append(g.type.text)
    return out


def marker_names(v: Validator, sc: ast.ScenarioDecl) -> set[str]:
    """Markers a test may name: the scenario's own and those the spec's targets name (a
    target name of a marker target counts too)."""
    names = {m.name.text for m in sc.markers}
    for t in v.p.targets.values():
        if t.expr.kind == "marker":
            names |= {t.expr.marker, t.name.text}
    return names


def validate_scenarios(v: Validator) -> None:
    for sc in v.p.scenarios.values():
        _Scenario(v, sc).check()


def test_nodes(expr: ast.Expr) -> Iterator[ast.Expr]:
    from hitabc.model.validate import walk_expr

    for node, _depth in walk_expr(expr):
        yield node


class _Scenario:
    def __init__(self, v: Validator, sc: ast.ScenarioDecl) -> None:
        self.v = v
        self.sc = sc
        self.what = f"scenario '{sc.name}'"
        self.groups: dict[str, str] = {}
        self.user = f"scenario {sc.name}"

    def check(self) -> None:
        self._one_off_lines()
        entry_ok = self._entry()
        self._field()
        self._markers()
        self._obstacles()
        if entry_ok:
            self._places()
            for test in (self.sc.success, self.sc.failure):
                if test is not None:
                    self._test(test)

    # -- lines ----------------------------------------------------------------------------
    def _one_off_lines(self) -> None:
        seen: dict[str, Span] = {}
        for kind, span, lead in self.sc.lines:
            if kind in ONE_OFF_LINES and kind in seen:
                self.v.error(
                    "E044",
                    f"{self.what} has a second '{kind}' line ('{kind} {lead} ...')",
                    span,
                    hint=f"the first is at {seen[kind]}",
                )
            seen.setdefault(kind, span)
        if self.sc.steps is not None and self.sc.steps < 1:
            span = next(s for k, s, _ in self.sc.lines if k == "steps")
            self.v.error("E044", f"{self.what}: 'steps {self.sc.steps}' runs nothing", span)

    def _entry(self) -> bool:
        sc, v = self.sc, self.v
        if sc.entry is None:
            v.error(
                "E044",
                f"{self.what} names no entry behavior",
                sc.name.span,
                hint="add a line 'entry Behavior'",
            )
            return False
        name = sc.entry.text
        params = v.p.behavior_params(name)
        if params is None or name == DONE:
            v.error(
                "E012",
                f"unknown behavior '{name}' as the entry of {self.what}"
                + did_you_mean(name, [*v.p.hfas, *v.p.aliases]),
                sc.entry.span,
            )
            return False
        if name in v.p.joints:
            v.error(
                "E029",
                f"'{name}' is a joint behavior; the entry of {self.what} is a behavior of "
                "an agent type or a controller",
                sc.entry.span,
            )
            return False
        if params:
            v.error(
                "E040",
                f"the entry '{name}' of {self.what} takes parameters ({', '.join(params)})",
                sc.entry.span,
                hint=f"bind them with an alias, e.g. 'behavior My{name} = {name}("
                + ", ".join(f"{q}: Goal" for q in params)
                + ")'",
            )
            return False
        if not self._entry_owner(name):
            return False
        self.groups = scenario_groups(v, name, v.p.scenario_owner(sc))
        v.edge(self.user, name, sc.entry.span)
        return bool(self.groups)

    def _entry_owner(self, name: str) -> bool:
        """`entry B on C`: C must be one of the owners B runs on."""
        on = self.sc.entry_owner
        owners = self.v.p.behavior_owners(name)
        if on is None or on.text in owners:
            return True
        self.v.error(
            "E029",
            f"the entry '{name}' of {self.what} runs on {', '.join(owners)}, not on "
            f"'{on}'" + did_you_mean(on.text, owners),
            on.span,
            hint=f"list '{on}' after 'for' in '{name}' to share it",
        )
        return False

    def _field(self) -> None:
        f = self.sc.field
        if f is None:
            return
        for side, word in ((f.width, "width"), (f.height, "height")):
            if not 0.0 < side <= MAX_SIDE:
                self.v.error(
                    "E037",
                    f"field {word} {side:g} of {self.what} is not between 0 and {MAX_SIDE:g}",
                    f.span,
                )

    def _inside(self, p: ast.Point, what: str) -> None:
        f = self.sc.field
        if f is None:
            self.v.error(
                "E037",
                f"{what} of {self.what} is given at ({p.x:g}, {p.y:g}), but the scenario "
                "has no 'field' line",
                p.span,
                hint="add 'field WIDTH x HEIGHT': positions run from (0, 0) to its far corner",
            )
            return
        if not (0.0 <= p.x <= f.width and 0.0 <= p.y <= f.height):
            self.v.error(
                "E037",
                f"{what} at ({p.x:g}, {p.y:g}) is outside the field of {self.what} "
                f"(0..{f.width:g} x 0..{f.height:g})",
                p.span,
            )

    def _region(self, r: ast.Region, what: str) -> None:
        self._inside(r.a, what)
        if self.sc.field is not None:
            self._inside(r.b, what)
        x0, y0, x1, y1 = r.bounds
        if x0 == x1 or y0 == y1:
            self.v.error("E037", f"{what} of {self.what} is an empty region", r.span)

    def _markers(self) -> None:
        seen: dict[str, ast.MarkerDecl] = {}
        for m in self.sc.markers:
            name = m.name.text
            if name in seen:
                self.v.error(
                    "E016",
                    f"marker '{name}' is placed twice in {self.what}",
                    m.name.span,
                    hint=f"first placed at {seen[name].name.span}",
                )
            seen.setdefault(name, m)
            if m.at is not None:
                self._inside(m.at, f"marker '{name}'")
            elif m.region is not None:
                self._region(m.region, f"the region of marker '{name}'")

    def _obstacles(self) -> None:
        for o in self.sc.obstacles:
            if o.kind == "circle":
                assert o.center is not None
                self._inside(o.center, "an obstacle")
                if o.radius <= 0.0:
                    self.v.error(
                        "E037",
                        f"the obstacle circle at ({o.center.x:g}, {o.center.y:g}) of "
                        f"{self.what} has radius {o.radius:g}: a radius is positive",
                        o.span,
                    )
            else:
                assert o.region is not None
                self._region(o.region, "an obstacle box")

    # -- placement --------------------------------------------------------------------------
    def _group(self, name: ast.Name, purpose: str) -> str | None:
        """The type of a group the scenario names, or None (reported)."""
        found = self.groups.get(name.text)
        if found is None:
            assert self.sc.entry is not None
            self.v.error(
                "E039",
                f"'{name}' is not a group that the entry '{self.sc.entry}' of {self.what} "
                f"runs{purpose}" + did_you_mean(name.text, self.groups),
                name.span,
                hint="groups are " + ", ".join(sorted(self.groups)),
            )
        return found

    def _places(self) -> None:
        seen: dict[str, ast.PlaceDecl] = {}
        for p in self.sc.places:
            name = p.group.text
            if self._group(p.group, "; it cannot be placed") is None:
                continue
            if name in seen:
                self.v.error(
                    "E016",
                    f"group '{name}' is placed twice in {self.what}",
                    p.group.span,
                    hint=f"first placed at {seen[name].group.span}",
                )
            seen.setdefault(name, p)
            if p.count is not None and p.count > MAX_PLACE:
                self.v.error(
                    "E037", f"{p.count} agents of '{name}' are more than {MAX_PLACE}", p.span
                )
            if p.region is not None:
                self._region(p.region, f"the region of '{name}'")
        every = self.sc.places and len(self.sc.places) == len(self.groups)
        if every and all(p.count == 0 for p in self.sc.places):
            self.v.error(
                "E039",
                f"{self.what} places no agent: every count is 0",
                self.sc.places[0].span,
            )

    # -- tests ------------------------------------------------------------------------------
    def _test(self, test: ast.TestDecl) -> None:
        from hitabc.model.validate import MAX_EXPR_DEPTH, walk_expr

        v = self.v
        for node, depth in walk_expr(test.expr):
            if depth > MAX_EXPR_DEPTH:
                v.error("E034", f"test nested deeper than {MAX_EXPR_DEPTH}", test.span)
                return
            if isinstance(node, ast.FeatureRef):
                self._bare_feature(node.call)
            elif isinstance(node, ast.InState):
                self._in_state(node)
            elif isinstance(node, ast.OverGroup):
                self._over_group(node)
            elif isinstance(node, ast.DistanceTest):
                self._group(node.group, "")
                self._marker(node.marker)
            elif isinstance(node, ast.FormationTest):
                for g in (node.head, node.tail):
                    self._group(g, "")
                self._marker(node.goal)

    def _bare_feature(self, call: ast.Call) -> None:
        assert self.sc.entry is not None
        owner = self.v.p.scenario_owner(self.sc)
        assert owner is not None
        if self.v.p.owner_kind(owner) == "agent":
            self.v.error(
                "E022",
                f"'{call.name}' in {self.what} reads no one agent: the entry runs on agents "
                f"of type '{owner}'",
                call.name.span,
                hint=f"aggregate it over them: Max({call} over {owner})",
            )
            return
        self.v.resolve_feature(call, owner, set(), self.user)

    def _in_state(self, node: ast.InState) -> None:
        self._group(node.group, "")
        state = node.state.text
        labels = {START, DONE}
        for b in self.v.p.hfas.values():
            labels |= {s.label.text for s in b.states}
        for a in self.v.p.agents.values():
            labels |= {p.name.text for p in a.primitives if p.kind == "atomic"}
        if state not in labels:
            self.v.error(
                "E026",
                f"no behavior has a state '{state}'" + did_you_mean(state, labels),
                node.state.span,
            )

    def _over_group(self, node: ast.OverGroup) -> None:
        agg = node.aggregator.text
        if agg not in AGGREGATORS:
            self.v.error(
                "E024",
                f"unknown aggregator '{agg}'" + did_you_mean(agg, AGGREGATORS),
                node.aggregator.span,
                hint="aggregators are " + ", ".join(AGGREGATORS),
            )
        kind = self._group(node.group, "")
        if kind is not None:
            self.v.resolve_feature(node.feature, kind, set(), self.user)

    def _marker(self, name: ast.Name) -> None:
        known = marker_names(self.v, self.sc)
        if name.text not in known:
            self.v.error(
                "E038",
                f"unknown marker '{name}' in {self.what}" + did_you_mean(name.text, known),
                name.span,
                hint="place it with 'marker NAME at (x, y)'",
            )


def scenario_calls(sc: ast.ScenarioDecl) -> list[ast.Call]:
    """The feature calls of a scenario's tests (for the unused-declaration lint)."""
    calls: list[ast.Call] = []
    for test in (sc.success, sc.failure):
        if test is None:
            continue
        for node in test_nodes(test.expr):
            if isinstance(node, ast.FeatureRef):
                calls.append(node.call)
            elif isinstance(node, ast.OverGroup):
                calls.append(node.feature)
    return calls
