"""The AST builder of `scenario` declarations (docs/language.md, Scenarios): a mixin of the
parser's builder, which supplies `_cover`, `_name` and `path`."""

from __future__ import annotations

from typing import Any

from lark import Token

from hitabc.core.errors import Span
from hitabc.syntax import ast


def tok_span(path: str, tok: Token) -> Span:
    return Span(path, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def lead(kind: str, value: object) -> str:
    if isinstance(value, ast.TestDecl):
        return ast.lead_word(value.expr)
    if isinstance(value, ast.FieldDecl):
        return f"{value.width:g} x {value.height:g}"
    if isinstance(value, tuple):  # an entry and the controller it runs on
        value = value[0]
    if isinstance(value, ast.Name):
        return value.text
    return str(value) if isinstance(value, int) else kind


class ScenarioBuilder:
    """Builder methods of the scenario rules; the parser's builder overrides the three
    helpers below."""

    path: str = "<string>"

    def _cover(self, children: object) -> Span:
        raise NotImplementedError

    def _name(self, tok: Token) -> ast.Name:
        raise NotImplementedError

    def scenario(self, children: list[Any]) -> Any:
        name, *lines = children
        one: dict[str, object] = {}
        many: dict[str, list[object]] = {"marker": [], "obstacle": [], "place": []}
        entry_owner = None
        for kind, value, _span in lines:
            if kind == "entry":
                value, owner = value
                entry_owner = entry_owner if "entry" in one else owner
            if kind in many:
                many[kind].append(value)
            else:
                one.setdefault(kind, value)
        return ast.ScenarioDecl(
            self._name(name),
            one.get("entry"),  # type: ignore[arg-type]
            one.get("field"),  # type: ignore[arg-type]
            tuple(many["marker"]),  # type: ignore[arg-type]
            tuple(many["obstacle"]),  # type: ignore[arg-type]
            tuple(many["place"]),  # type: ignore[arg-type]
            one.get("success"),  # type: ignore[arg-type]
            one.get("failure"),  # type: ignore[arg-type]
            one.get("steps"),  # type: ignore[arg-type]
            self._cover(children),
            tuple((kind, span, lead(kind, value)) for kind, value, span in lines),
            entry_owner,
        )

    def sc_entry(self, children: list[Any]) -> Any:
        name = self._name(children[0])
        owner = self._name(children[1]) if children[1] is not None else None
        return "entry", (name, owner), name.span

    def sc_field(self, children: list[Any]) -> Any:
        w, h, edges = children
        span = self._cover([c for c in children if c is not None])
        edge = str(edges) if edges is not None else "walled"
        return "field", ast.FieldDecl(float(w), float(h), edge, span), span

    def sc_marker_at(self, children: list[Any]) -> Any:
        name, point = children
        span = self._cover(children)
        return "marker", ast.MarkerDecl(self._name(name), point, None, span), span

    def sc_marker_in(self, children: list[Any]) -> Any:
        name, region = children
        span = self._cover(children)
        return "marker", ast.MarkerDecl(self._name(name), None, region, span), span

    def sc_circle(self, children: list[Any]) -> Any:
        center, radius = children
        span = self._cover(children)
        return "obstacle", ast.ObstacleDecl("circle", span, center, float(radius)), span

    def sc_box(self, children: list[Any]) -> Any:
        (region,) = children
        return "obstacle", ast.ObstacleDecl("box", region.span, region=region), region.span

    def sc_place(self, children: list[Any]) -> Any:
        name, count, *options = children
        region, arrange, heading = None, "random", None
        for kind, value in options:
            if kind == "region":
                region = value
            elif kind == "arrange":
                arrange = value
            else:
                heading = value
        span = self._cover([c for c in children if c is not None])
        decl = ast.PlaceDecl(
            self._name(name),
            int(count) if count is not None else None,
            region,
            arrange,
            heading,
            span,
        )
        return "place", decl, span

    def place_region(self, children: list[Any]) -> Any:
        return "region", children[0]

    def place_arrange(self, children: list[Any]) -> Any:
        return "arrange", str(children[0])

    def place_heading(self, children: list[Any]) -> Any:
        return "heading", children[0][0]

    def place_heading_random(self, children: list[Any]) -> Any:
        return "heading", None

    def sc_success(self, children: list[Any]) -> Any:
        expr, hold = children
        span = self._cover([c for c in children if c is not None])
        test = ast.TestDecl(expr, int(hold) if hold is not None else None, span)
        return "success", test, span

    def sc_failure(self, children: list[Any]) -> Any:
        (expr,) = children
        span = self._cover(children)
        return "failure", ast.TestDecl(expr, None, span), span

    def sc_steps(self, children: list[Any]) -> Any:
        (tok,) = children
        return "steps", int(tok), tok_span(self.path, tok)

    def point(self, children: list[Any]) -> Any:
        (x, _), (y, _) = children
        return ast.Point(x, y, self._cover(children))

    def region(self, children: list[Any]) -> Any:
        a, b = children
        return ast.Region(a, b, self._cover(children))

    def signed(self, children: list[Any]) -> Any:
        value = float(children[-1])
        return (-value if len(children) == 2 else value), self._cover(children)

    def in_state(self, children: list[Any]) -> Any:
        quant, group, state = children
        return ast.InState(str(quant), self._name(group), self._name(state), self._cover(children))

    def over_group(self, children: list[Any]) -> Any:
        agg, feature, group = children
        return ast.OverGroup(self._name(agg), feature, self._name(group), self._cover(children))

    def distance_test(self, children: list[Any]) -> Any:
        group, marker = children
        return ast.DistanceTest(self._name(group), self._name(marker), self._cover(children))

    def formation_test(self, children: list[Any]) -> Any:
        head, tail, goal, (angle, _) = children
        return ast.FormationTest(
            self._name(head), self._name(tail), self._name(goal), angle, self._cover(children)
        )
