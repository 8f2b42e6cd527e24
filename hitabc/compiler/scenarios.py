"""Scenarios compiled into the library's `scenarios` section (docs/library-format.md): plain
data the runtime builds a world and judges a run from."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from hitabc.syntax import ast

if TYPE_CHECKING:
    from hitabc.compiler.compiler import Compiler


def _region(r: ast.Region) -> list[float]:
    return list(r.bounds)


def scenario_entries(compiler: Compiler) -> list[str]:
    p = compiler.program
    return sorted(
        {
            p.entry_key(sc.entry.text, p.scenario_owner(sc))
            for sc in p.scenarios.values()
            if sc.entry
        }
    )


def compile_scenarios(compiler: Compiler, entries: set[str]) -> dict[str, Any]:
    return {
        name: compile_scenario(compiler, sc)
        for name, sc in sorted(compiler.program.scenarios.items())
        if sc.entry is not None
        and compiler.program.entry_key(sc.entry.text, compiler.program.scenario_owner(sc))
        in entries
    }


def compile_scenario(compiler: Compiler, sc: ast.ScenarioDecl) -> dict[str, Any]:
    assert sc.entry is not None
    p = compiler.program
    owner = p.scenario_owner(sc) or ""
    groups = _groups(compiler, owner)
    f = sc.field
    markers: dict[str, Any] = {}
    for m in sc.markers:
        if m.at is not None:
            markers[m.name.text] = {"at": [m.at.x, m.at.y]}
        elif m.region is not None:
            markers[m.name.text] = {"region": _region(m.region)}
    obstacles: list[dict[str, Any]] = []
    for o in sc.obstacles:
        if o.kind == "circle" and o.center is not None:
            obstacles.append(
                {"kind": "circle", "center": [o.center.x, o.center.y], "radius": o.radius}
            )
        elif o.region is not None:
            obstacles.append({"kind": "box", "region": _region(o.region)})
    tests = _Tests(compiler, owner, groups, sc)
    return {
        "entry": p.entry_key(sc.entry.text, owner),
        "field": None if f is None else {"width": f.width, "height": f.height, "edges": f.edges},
        "markers": markers,
        "obstacles": obstacles,
        "place": {
            pl.group.text: {
                "count": pl.count,
                "region": _region(pl.region) if pl.region is not None else None,
                "arrange": pl.arrange,
                "heading": pl.heading,
            }
            for pl in sc.places
        },
        "success": None
        if sc.success is None
        else {"test": tests.tree(sc.success.expr), "hold": sc.success.hold},
        "failure": None if sc.failure is None else {"test": tests.tree(sc.failure.expr)},
        "steps": sc.steps,
    }


def _groups(compiler: Compiler, owner: str) -> dict[str, str]:
    p = compiler.program
    if p.owner_kind(owner) == "agent":
        return {owner: owner}
    out: dict[str, str] = {}
    todo, seen = [owner], set()
    while todo:
        ctl = todo.pop()
        if ctl in seen or ctl not in p.controllers:
            continue
        seen.add(ctl)
        for g in p.controllers[ctl].groups:
            out.setdefault(g.name.text, g.type.text)
            todo.append(g.type.text)
    return out


class _Tests:
    def __init__(
        self, compiler: Compiler, owner: str, groups: dict[str, str], sc: ast.ScenarioDecl
    ) -> None:
        self.c = compiler
        self.owner = owner
        self.groups = groups
        self.placed = {m.name.text for m in sc.markers}

    def marker(self, name: str) -> str:
        """A marker's name: a target of a marker names the marker it stands for."""
        t = self.c.program.targets.get(name)
        if name not in self.placed and t is not None and t.expr.kind == "marker":
            return t.expr.marker
        return name

    def tree(self, expr: ast.Expr) -> dict[str, Any]:
        if isinstance(expr, ast.Number):
            return {"const": expr.value}
        if isinstance(expr, ast.FeatureRef):
            return {"feature": self.c.feature_spec(expr.call, self.owner, {})}
        if isinstance(expr, ast.InState):
            return {
                "in_state": {
                    "quantifier": expr.quantifier,
                    "group": expr.group.text,
                    "state": expr.state.text,
                }
            }
        if isinstance(expr, ast.OverGroup):
            kind = self.groups[expr.group.text]
            return {
                "over": {
                    "aggregator": expr.aggregator.text,
                    "group": expr.group.text,
                    "feature": self.c.feature_spec(expr.feature, kind, {}),
                    "label": str(expr.feature),
                }
            }
        if isinstance(expr, ast.DistanceTest):
            return {"distance": {"group": expr.group.text, "marker": self.marker(expr.marker.text)}}
        if isinstance(expr, ast.FormationTest):
            return {
                "formation": {
                    "head": expr.head.text,
                    "tail": expr.tail.text,
                    "goal": self.marker(expr.goal.text),
                    "angle": expr.angle,
                }
            }
        if isinstance(expr, ast.Unary):
            return {"op": "not" if expr.op == "not" else "neg", "args": [self.tree(expr.operand)]}
        assert isinstance(expr, ast.Binary)
        return {"op": expr.op, "args": [self.tree(expr.left), self.tree(expr.right)]}


def test_targets(tree: dict[str, Any]) -> set[str]:
    """Targets the features of a compiled test read."""
    out: set[str] = set()
    stack = [tree]
    while stack:
        node = stack.pop()
        spec = node.get("feature") or node.get("over", {}).get("feature")
        if spec:
            specs = [spec]
            while specs:
                s = specs.pop()
                out.update(t for t in s.get("targets", ()) if t)
                specs.extend(s.get("per_group", {}).values())
        stack.extend(node.get("args", ()))
    return out
