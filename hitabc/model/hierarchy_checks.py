"""The checks of a Program's validation that read the whole dependency graph: cycles in
the behavior and controller hierarchies, the primitives each agent type needs, and the lints
(states never entered or left, declarations never used, a Done no path reaches). The
Validator (hitabc.model.validate) runs them after the per-declaration checks."""

from __future__ import annotations

from collections.abc import Iterator

from hitabc.core.errors import Diagnostic, Severity, Span
from hitabc.core.vocabulary import BUILTIN_FEATURES, DONE, START
from hitabc.model.graph import DiGraph, simple_cycles
from hitabc.model.program import Program
from hitabc.syntax import ast


def walk_expr(expr: ast.Expr) -> Iterator[tuple[ast.Expr, int]]:
    """Every node of a condition with its depth, without recursion (conditions may be deep)."""
    stack: list[tuple[ast.Expr, int]] = [(expr, 1)]
    while stack:
        node, depth = stack.pop()
        yield node, depth
        if isinstance(node, ast.Binary):
            stack.append((node.right, depth + 1))
            stack.append((node.left, depth + 1))
        elif isinstance(node, ast.Unary):
            stack.append((node.operand, depth + 1))


class HierarchyChecks:
    """Reporting, and the checks over the whole graph; the Validator holds the program."""

    p: Program
    diags: list[Diagnostic]
    graph: DiGraph
    _values: set[str]
    target_groups: dict[str, int]

    # -- reporting ------------------------------------------------------------------------
    def error(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diags.append(Diagnostic(code, message, span, hint=hint))

    def warn(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diags.append(Diagnostic(code, message, span, Severity.WARNING, hint))

    def edge(self, src: str, dst: str, span: Span, kind: str = "uses") -> None:
        self.graph.add_edge(src, dst, span=span, kind=kind)

    # -- the hierarchy --------------------------------------------------------------------
    def _edges_among(self, kinds: set[str]) -> DiGraph:
        nodes = [n for n, k in self.graph.nodes(data="kind") if k in kinds]
        return self.graph.subgraph(nodes)

    def _validate_cycles(self) -> None:
        for kinds, what, hint in (
            (
                {"behavior", "alias", "joint"},
                "behavior",
                "a behavior cannot contain itself, directly or through others",
            ),
            # A controller among its own groups would make an infinitely deep team.
            (
                {"controller"},
                "controller",
                "a controller cannot be a group of itself, directly or through others",
            ),
        ):
            sub = self._edges_among(kinds)
            for cycle in simple_cycles(sub):
                first = min(cycle)  # report each cycle once, at its smallest name
                i = cycle.index(first)
                cycle = cycle[i:] + cycle[:i]
                span = sub.edges[cycle[0], cycle[1 % len(cycle)]]["span"]
                chain = " -> ".join([*cycle, cycle[0]])
                self.error("E023", f"cyclic {what} hierarchy: {chain}", span, hint=hint)

    def needs(self, name: str) -> dict[str, tuple[str, Span]]:
        """Primitives (name -> (kind, where first used)) a behavior needs, transitively.
        Depth first in declaration order, with an explicit stack: hierarchies may be deep."""
        out: dict[str, tuple[str, Span]] = {}
        seen = {name}
        stack = [iter(self._direct_needs(name))]
        while stack:
            item = next(stack[-1], None)
            if item is None:
                stack.pop()
            elif item[0] != "behavior":
                out.setdefault(item[1], (item[0], item[2]))
            elif item[1] not in seen:
                seen.add(item[1])
                stack.append(iter(self._direct_needs(item[1])))
        return out

    def _direct_needs(self, name: str) -> list[tuple[str, str, Span]]:
        """(kind, name, span) of what a behavior runs and reads; kind 'behavior' for a sub-HFA
        or alias, else 'atomic' or 'feature'."""
        b = self.p.hfas.get(name)
        if b is not None and self.p.owner_kind(b.owner.text) == "agent":
            items = []
            for s in b.states:
                n = s.call.name.text
                if n in self.p.hfas or n in self.p.aliases:
                    items.append(("behavior", n, s.call.name.span))
                elif n != DONE:
                    items.append(("atomic", n, s.call.name.span))
            return items + [
                ("feature", f.name.text, f.name.span)
                for f in b.features
                if f.name.text not in BUILTIN_FEATURES
            ]
        alias = self.p.aliases.get(name)
        if alias is not None:
            return [("behavior", alias.call.name.text, alias.call.name.span)]
        return []

    def _missing_for(self, behavior: str, agent: str) -> list[tuple[str, str]]:
        have = {p.name.text for p in self.p.all_primitives(agent)}
        return [(k, kind) for k, (kind, _) in self.needs(behavior).items() if k not in have]

    def _validate_primitive_needs(self) -> None:
        """A behavior handed to an agent type of another kind must find its primitives."""
        for b in self.p.hfas.values():
            if self.p.owner_kind(b.owner.text) != "agent":
                continue
            for s in b.states:
                self._check_needs(s.call, b.owner.text, f"agent type '{b.owner}'")
        for j in self.p.joints.values():
            for ctl in dict.fromkeys(c.text for c in j.all_controllers()):
                self._check_member_needs(j, ctl)

    def _check_member_needs(self, j: ast.JointDecl, controller: str) -> None:
        for g, m in self.p.joint_members(j, controller):
            if m.call is not None and g.type.text in self.p.agents:
                self._check_needs(
                    m.call, g.type.text, f"group {g.index} '{g.name}' (agent type '{g.type}')"
                )

    def _check_needs(self, call: ast.Call, agent: str, who: str) -> None:
        name = call.name.text
        if name not in self.p.hfas and name not in self.p.aliases:
            return
        if self.p.behavior_owner(name) == agent:
            return
        for prim, kind in self._missing_for(name, agent):
            self.error(
                "E021",
                f"'{name}' needs the {kind} '{prim}', which {who} does not have",
                call.name.span,
                hint=f"add '{prim}' to agent {agent}, or use another behavior",
            )

    # -- lints ----------------------------------------------------------------------------
    def _in_root(self, span: Span) -> bool:
        return span.file in self.p.root_files

    def _lint_states(self) -> None:
        for b in self.p.hfas.values():
            if not b.has_transitions or not self._in_root(b.span):
                continue
            labels = {s.label.text for s in b.states}  # a set: asked once per state below
            if b.start is not None and b.start.text not in labels:
                continue  # an unknown start state is an error (E026); reachability is moot
            start = b.start.text if b.start else START
            out: dict[str, set[str]] = {}
            for r in b.rules:
                out.setdefault(r.source.text, set()).add(r.target.text)
            reached, todo = {start}, [start]
            while todo:
                for nxt in out.get(todo.pop(), ()):
                    nxt = start if nxt == DONE else nxt
                    if nxt not in reached:
                        reached.add(nxt)
                        todo.append(nxt)
            done_targeted = any(r.target.text == DONE for r in b.rules)
            for s in b.states:
                label = s.label.text
                if label == DONE:
                    reached_done = done_targeted and any(
                        r.source.text in reached for r in b.rules if r.target.text == DONE
                    )
                    if not reached_done:
                        self.warn(
                            "W104",
                            f"Done is never reached in '{b.name}'",
                            s.label.span,
                            hint="add a transition '... -> Done when ...'",
                        )
                    continue
                if label not in reached:
                    self.warn(
                        "W101",
                        f"state '{label}' of '{b.name}' is unreachable",
                        s.label.span,
                        hint=f"no transition leads to it from {start}",
                    )
                elif DONE in labels and label not in out:
                    self.warn(
                        "W102",
                        f"state '{label}' of '{b.name}' has no way out",
                        s.label.span,
                        hint="add a transition from it",
                    )

    def _lint_unused(self) -> None:
        used = {dst for _, dst in self.graph.edges}
        # Behaviors (HFAs and bound aliases) are exempt: an unused one is a top-level behavior.
        for table, what in (
            (self.p.targets, "target"),
            (self.p.joints, "joint behavior"),
            (self.p.group_features, "group feature"),
        ):
            for name, decl in table.items():
                if name not in used and self._in_root(decl.span) and not self._used_as_value(name):
                    self.warn("W103", f"{what} '{name}' is never used", decl.name.span)

    def _used_as_value(self, name: str) -> bool:
        if not hasattr(self, "_values"):
            self._values = self._collect_values()
        return name in self._values

    def _collect_values(self) -> set[str]:
        vals: set[str] = set()
        calls: list[ast.Call] = []
        for b in self.p.hfas.values():
            calls += [s.call for s in b.states] + list(b.features)
            for r in b.rules:
                if r.condition is not None:
                    calls += [
                        n.call for n, _ in walk_expr(r.condition) if isinstance(n, ast.FeatureRef)
                    ]
        calls += [a.call for a in self.p.aliases.values()]
        for j in self.p.joints.values():
            calls += [m.call for m in j.members if m.call]
            vals |= {r.target.text for r in j.requires}
        calls += [g.feature for g in self.p.group_features.values()]
        from hitabc.model.scenarios import scenario_calls

        for sc in self.p.scenarios.values():
            calls += scenario_calls(sc)
        for c in calls:
            # A name referenced where it does not fit was reported as an error; not unused.
            vals |= {c.name.text, *(a.value.text for a in c.args)}
        return vals

    def _lint_done_reachable(self) -> None:
        """A parent that reads Done needs some state whose behavior can finish."""
        for b in self.p.hfas.values():
            if not self._in_root(b.span) or not any(f.name.text == DONE for f in b.features):
                continue
            if not any(self._can_finish(s.call.name.text) for s in b.states):
                span = next(f.span for f in b.features if f.name.text == DONE)
                self.warn(
                    "W104",
                    f"'{b.name}' reads Done, but none of its states can finish",
                    span,
                    hint="a sub-behavior needs a Done state",
                )

    def _can_finish(self, name: str) -> bool:
        """Whether running `name` can set the Done flag: an HFA with a Done state, or an alias
        or joint behavior that reaches one (a worklist: hierarchies may be deep)."""
        seen: set[str] = set()
        todo = [name]
        while todo:
            n = todo.pop()
            if n in seen:
                continue
            seen.add(n)
            if n in self.p.hfas:
                if any(s.label.text == DONE for s in self.p.hfas[n].states):
                    return True
            elif n in self.p.aliases:
                todo.append(self.p.aliases[n].call.name.text)
            elif n in self.p.joints:
                for m in self.p.joints[n].members:
                    if m.call is not None:
                        if m.call.name.text == DONE:
                            return True
                        todo.append(m.call.name.text)
        return False
