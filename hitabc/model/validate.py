"""Semantic validation of a Program: a row of small `_validate_<rule>` checks that collect
every error and lint with its source span, and the dependency graph they share."""

from __future__ import annotations

from collections.abc import Iterator

from hitabc.core.catalog import PrimitiveKind
from hitabc.core.errors import Diagnostic, Severity, Span
from hitabc.core.names import did_you_mean
from hitabc.core.vocabulary import AGGREGATORS, DONE, RESERVED_STATES, START
from hitabc.model.graph import DiGraph, simple_cycles
from hitabc.model.program import Program
from hitabc.syntax import ast

RESERVED = RESERVED_STATES
MAX_EXPR_DEPTH = 100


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


class Validator:
    """Checks one Program; `run()` returns every diagnostic sorted by position."""

    def __init__(self, program: Program) -> None:
        self.p = program
        self.diags: list[Diagnostic] = []
        self.graph: DiGraph = program.graph
        self.target_groups: dict[str, int] = {}

    def run(self) -> list[Diagnostic]:
        for check in (
            self._validate_reserved_names,
            self._validate_agents,
            self._validate_controllers,
            self._validate_targets,
            self._validate_aliases,
            self._validate_hfas,
            self._validate_joints,
            self._validate_group_features,
            self._validate_cycles,
            self._validate_primitive_needs,
            self._validate_scenarios,
            self._lint_states,
            self._lint_unused,
            self._lint_done_reachable,
        ):
            check()
        return sorted(set(self.diags), key=Diagnostic.sort_key)

    def _validate_scenarios(self) -> None:
        from hitabc.model.scenarios import validate_scenarios

        validate_scenarios(self)

    # -- reporting ------------------------------------------------------------------------
    def error(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diags.append(Diagnostic(code, message, span, hint=hint))

    def warn(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diags.append(Diagnostic(code, message, span, Severity.WARNING, hint))

    def edge(self, src: str, dst: str, span: Span, kind: str = "uses") -> None:
        self.graph.add_edge(src, dst, span=span, kind=kind)

    # -- declarations -----------------------------------------------------------------------
    def _validate_reserved_names(self) -> None:
        for src in self.p.files:
            for decl in src.decls:
                if decl.name.text in RESERVED:
                    self.error(
                        "E032",
                        f"'{decl.name.text}' is reserved and cannot be declared",
                        decl.name.span,
                    )

    def _validate_agents(self) -> None:
        for agent in self.p.agents.values():
            self.graph.add_node(agent.name.text, kind="agent")
            seen: set[str] = set()
            for prim in agent.primitives:
                self._validate_primitive_decl(agent, prim, seen)

    def _validate_primitive_decl(
        self, agent: ast.AgentDecl, prim: ast.PrimDecl, seen: set[str]
    ) -> None:
        name = prim.name.text
        if name in seen:
            self.error(
                "E016", f"'{name}' is declared twice for agent type '{agent.name}'", prim.name.span
            )
        seen.add(name)
        if name == DONE:
            self.error("E032", "'Done' is built in; do not declare it", prim.name.span)
            return
        spec = self.p.catalog.get(name)
        kind = PrimitiveKind(prim.kind)
        word = "atomic behavior" if kind is PrimitiveKind.ATOMIC else "feature"
        if spec is None:
            self.error(
                "E025",
                f"unknown primitive {word} '{name}'"
                + did_you_mean(name, self.p.catalog.names(kind)),
                prim.name.span,
                hint="see docs/primitives.md, or load your own with --primitives",
            )
        elif spec.kind is not kind:
            other = "feature" if kind is PrimitiveKind.ATOMIC else "atomic behavior"
            self.error(
                "E025",
                f"'{name}' is a {other}, not an {word}"
                if word[0] == "a"
                else f"'{name}' is an {other}, not a {word}",
                prim.name.span,
                hint=f"list it under '{spec.kind.value}'",
            )
        elif len(prim.params) != spec.arity:
            self.error(
                "E017",
                f"primitive '{name}' takes {spec.arity} parameter(s) "
                f"({', '.join(spec.params) or 'none'}), not {len(prim.params)}",
                prim.span,
            )

    def _validate_controllers(self) -> None:
        for ctl in self.p.controllers.values():
            self.graph.add_node(ctl.name.text, kind="controller")
            if not ctl.groups:
                self.error("E028", f"controller '{ctl.name}' has no groups", ctl.name.span)
            names: set[str] = set()
            indices: dict[int, ast.GroupDecl] = {}
            for g in ctl.groups:
                if g.name.text in names:
                    self.error(
                        "E016", f"group name '{g.name}' is used twice in '{ctl.name}'", g.name.span
                    )
                names.add(g.name.text)
                if g.index in indices:
                    self.error("E016", f"group {g.index} is declared twice in '{ctl.name}'", g.span)
                indices[g.index] = g
                if self.p.owner_kind(g.type.text) is None:
                    self.error(
                        "E015",
                        f"unknown agent type or controller '{g.type}'"
                        + did_you_mean(g.type.text, [*self.p.agents, *self.p.controllers]),
                        g.type.span,
                    )
                else:
                    self.edge(ctl.name.text, g.type.text, g.type.span, "group")
            missing = sorted(set(range(len(ctl.groups))) - set(indices))
            for g in ctl.groups:
                if g.index >= len(ctl.groups) and missing:
                    self.error(
                        "E028",
                        f"group {g.index} of '{ctl.name}': groups must be "
                        f"numbered 0 to {len(ctl.groups) - 1}",
                        g.span,
                        hint=f"group {missing[0]} is missing",
                    )

    def _validate_targets(self) -> None:
        max_groups = max((len(c.groups) for c in self.p.controllers.values()), default=0)
        for t in self.p.targets.values():
            self.graph.add_node(t.name.text, kind="target")
            expr = t.expr
            if expr.kind != "closest" or expr.scope != "group":
                continue
            assert expr.group_span is not None
            if isinstance(expr.group, int):
                # Only a target in use must fit: a library of targets (robot.hitab) may offer
                # more groups than a spec's controllers have, or be checked on its own.
                if (
                    expr.group >= max_groups
                    and self.p.controllers
                    and self._used_as_value(t.name.text)
                ):
                    self.error(
                        "E019",
                        f"group {expr.group} is outside every controller "
                        f"(the largest has {max_groups} group(s))",
                        expr.group_span,
                    )
                else:
                    self.target_groups[t.name.text] = expr.group
                continue
            assert isinstance(expr.group, ast.Name)
            found = {self.p.group_index(c, expr.group.text) for c in self.p.controllers}
            found.discard(None)
            if not found:
                names = [g.name.text for c in self.p.controllers.values() for g in c.groups]
                self.error(
                    "E019",
                    f"no controller has a group named '{expr.group}'"
                    + did_you_mean(expr.group.text, names),
                    expr.group_span,
                )
            elif len(found) > 1:
                self.error(
                    "E019",
                    f"group '{expr.group}' has different indices in different controllers",
                    expr.group_span,
                    hint="use the group's index",
                )
            else:
                self.target_groups[t.name.text] = found.pop()  # type: ignore[assignment]

    # -- calls and arguments --------------------------------------------------------------
    def check_args(
        self, call: ast.Call, params: tuple[str, ...], scope: set[str], what: str
    ) -> None:
        """Arguments of a call: count, keyword names, and each value a parameter or target."""
        bound: set[str] = set()
        positional = [a for a in call.args if a.key is None]
        if len(positional) > len(params):
            self.error(
                "E017",
                f"{what} takes {len(params)} argument(s) "
                f"({', '.join(params) or 'none'}), got {len(call.args)}",
                call.span,
            )
            return
        bound.update(params[: len(positional)])
        for arg in call.args:
            if arg.key is not None:
                key = arg.key.text
                if key not in params:
                    self.error(
                        "E018",
                        f"{what} has no parameter '{key}'" + did_you_mean(key, params),
                        arg.key.span,
                        hint=f"its parameters are {', '.join(params) or 'none'}",
                    )
                    continue
                if key in bound:
                    self.error("E017", f"parameter '{key}' of {what} is bound twice", arg.key.span)
                bound.add(key)
            self.check_value(arg.value, scope)
        missing = [p for p in params if p not in bound]
        if missing:
            self.error(
                "E017",
                f"{what} takes {len(params)} argument(s) "
                f"({', '.join(params)}); '{', '.join(missing)}' not bound",
                call.span,
                hint=f"write {call.name}({', '.join(f'{p}: ...' for p in missing)})"
                if not call.args
                else "",
            )

    def check_value(self, value: ast.Name, scope: set[str]) -> None:
        name = value.text
        if name in scope or name in self.p.targets:
            return
        kind = (
            "a behavior"
            if name in self.p.behavior_names()
            else "a feature"
            if name in self.p.feature_names()
            else None
        )
        if kind:
            self.error("E041", f"'{name}' is {kind}, not a target or parameter", value.span)
            return
        self.error(
            "E014",
            f"unknown target or parameter '{name}'" + did_you_mean(name, [*scope, *self.p.targets]),
            value.span,
        )

    def params_of(self, decl_params: tuple[ast.Name, ...], what: str) -> set[str]:
        seen: set[str] = set()
        for p in decl_params:
            if p.text in seen:
                self.error("E016", f"parameter '{p}' of {what} is declared twice", p.span)
            if p.text in self.p.targets:
                self.warn("W103", f"parameter '{p}' of {what} hides the target '{p}'", p.span)
            seen.add(p.text)
        return seen

    # -- behavior references --------------------------------------------------------------
    def resolve_behavior(self, call: ast.Call, owner: str, scope: set[str], user: str) -> None:
        """A behavior run by `owner` (an agent type or controller) in a state or a member."""
        name = call.name.text
        kind = self.p.owner_kind(owner)
        if name == DONE:
            self.check_args(call, (), scope, "'Done'")
            return
        params = self.p.behavior_params(name)
        if kind == "agent":
            atomics = self.p.agent_primitives(owner, PrimitiveKind.ATOMIC)
            if name in atomics:
                self.check_args(
                    call, tuple(p.text for p in atomics[name].params), scope, f"'{name}'"
                )
                return
            if name in self.p.joints:
                self.error(
                    "E029",
                    f"'{name}' is a joint behavior; only a controller can run "
                    f"it, not agent type '{owner}'",
                    call.name.span,
                )
                return
            sub_owner = self.p.behavior_owner(name)
            if params is not None and sub_owner in self.p.controllers:
                self.error(
                    "E029",
                    f"'{name}' runs on controller '{sub_owner}', not on agent type '{owner}'",
                    call.name.span,
                )
                return
            spec = self.p.catalog.get(name)
            if params is None and spec is not None and spec.kind is PrimitiveKind.ATOMIC:
                self.error(
                    "E021",
                    f"agent type '{owner}' does not declare the atomic behavior '{name}'",
                    call.name.span,
                    hint=f"add '{name}' to the 'atomic' line of agent {owner}",
                )
                return
            candidates = [*atomics, *self.p.hfas, *self.p.aliases]
        else:
            if params is not None:
                sub_owner = self.p.behavior_owner(name)
                # An unknown owner was reported where it was declared (E015).
                if (
                    sub_owner is not None
                    and sub_owner != owner
                    and self.p.owner_kind(sub_owner) is not None
                ):
                    self.error(
                        "E029",
                        f"'{name}' runs on '{sub_owner}', not on controller '{owner}'",
                        call.name.span,
                    )
                    return
            elif self._is_any_atomic(name):
                self.error(
                    "E029",
                    f"'{name}' is an atomic behavior of agents; controller "
                    f"'{owner}' runs joint behaviors",
                    call.name.span,
                    hint="wrap it in a joint behavior",
                )
                return
            candidates = [*self.p.joints, *self.p.hfas, *self.p.aliases]
        if params is None:
            self.error(
                "E012",
                f"unknown behavior '{name}'" + did_you_mean(name, candidates),
                call.name.span,
            )
            return
        self.edge(user, name, call.name.span)
        self.check_args(call, params, scope, f"'{name}'")

    def _is_any_atomic(self, name: str) -> bool:
        spec = self.p.catalog.get(name)
        return spec is not None and spec.kind is PrimitiveKind.ATOMIC

    def resolve_feature(self, call: ast.Call, owner: str, scope: set[str], user: str) -> None:
        """A feature read by a behavior or a group feature on `owner`."""
        name = call.name.text
        if name == DONE:
            self.check_args(call, (), scope, "'Done'")
            return
        if self.p.owner_kind(owner) == "agent":
            feats = self.p.agent_primitives(owner, PrimitiveKind.FEATURE)
            if name in feats:
                self.check_args(call, tuple(p.text for p in feats[name].params), scope, f"'{name}'")
                return
            if name in self.p.group_features:
                self.error(
                    "E022",
                    f"'{name}' is a group feature; agent type '{owner}' cannot read it",
                    call.name.span,
                )
                return
            spec = self.p.catalog.get(name)
            if spec is not None and spec.kind is PrimitiveKind.FEATURE:
                self.error(
                    "E022",
                    f"agent type '{owner}' does not declare the feature '{name}'",
                    call.name.span,
                    hint=f"add '{name}' to the 'feature' line of agent {owner}",
                )
                return
            candidates = list(feats)
        else:
            gf = self.p.group_features.get(name)
            if gf is not None:
                if gf.controller.text != owner:
                    self.error(
                        "E022",
                        f"group feature '{name}' is defined on '{gf.controller}', not on '{owner}'",
                        call.name.span,
                    )
                    return
                self.edge(user, name, call.name.span, "feature")
                self.check_args(call, tuple(p.text for p in gf.params), scope, f"'{name}'")
                return
            if self.p.catalog.get(name) is not None:
                self.error(
                    "E022",
                    f"'{name}' is an agent feature; controller '{owner}' reads group features",
                    call.name.span,
                    hint="define a group feature that aggregates it",
                )
                return
            candidates = [n for n, g in self.p.group_features.items() if g.controller.text == owner]
        self.error(
            "E013", f"unknown feature '{name}'" + did_you_mean(name, candidates), call.name.span
        )

    # -- behaviors ------------------------------------------------------------------------
    def _validate_aliases(self) -> None:
        for alias in self.p.aliases.values():
            name = alias.name.text
            self.graph.add_node(name, kind="alias")
            scope = self.params_of(alias.params, f"'{name}'")
            base = alias.call.name.text
            if base in self.p.joints:
                self.error(
                    "E029",
                    f"'{base}' is a joint behavior; a bound alias renames an "
                    "agent or controller behavior",
                    alias.call.name.span,
                )
                continue
            params = self.p.behavior_params(base) if base != DONE else None
            if params is None:
                self.error(
                    "E012",
                    f"unknown behavior '{base}'"
                    + did_you_mean(base, [*self.p.hfas, *self.p.aliases]),
                    alias.call.name.span,
                )
                continue
            self.edge(name, base, alias.call.name.span)
            self.check_args(alias.call, params, scope, f"'{base}'")

    def _validate_hfas(self) -> None:
        for b in self.p.hfas.values():
            self._validate_hfa(b)

    def _validate_hfa(self, b: ast.BehaviorDecl) -> None:
        name = b.name.text
        self.graph.add_node(name, kind="behavior")
        scope = self.params_of(b.params, f"'{name}'")
        owner = b.owner.text
        if self.p.owner_kind(owner) is None:
            self.error(
                "E015",
                f"unknown agent type or controller '{owner}'"
                + did_you_mean(owner, [*self.p.agents, *self.p.controllers]),
                b.owner.span,
            )
            return
        if not b.states:
            self.error(
                "E026",
                f"behavior '{name}' declares no states",
                b.name.span,
                hint="add a line 'states A, B, Done'",
            )
        labels: dict[str, ast.StateDecl] = {}
        for s in b.states:
            label = s.label.text
            if label == START:
                self.error(
                    "E032", "'Start' is the implicit initial state; do not declare it", s.label.span
                )
            elif label in labels:
                self.error(
                    "E027",
                    f"state '{label}' is declared twice in '{name}'",
                    s.label.span,
                    hint="give one a label: 'Other = Behavior(...)'",
                )
            elif label == DONE and s.call.name.text != DONE:
                self.error("E032", "the label 'Done' is reserved for the Done state", s.label.span)
            labels[label] = s
            self.resolve_behavior(s.call, owner, scope, name)
        feature_texts: set[str] = set()
        for f in b.features:
            text = str(f)
            if text in feature_texts:
                self.error("E016", f"feature '{text}' is listed twice in '{name}'", f.span)
            feature_texts.add(text)
            self.resolve_feature(f, owner, scope, name)
        if b.start is not None and b.start.text not in labels:
            self.error(
                "E026",
                f"start state '{b.start}' is not a state of '{name}'"
                + did_you_mean(b.start.text, labels),
                b.start.span,
            )
        reads = self._validate_reads(b, labels, feature_texts)
        self._validate_learners(b)
        for rule in b.rules:
            self._validate_rule(b, rule, labels, feature_texts, reads.get(rule.source.text))

    def _validate_learners(self, b: ast.BehaviorDecl) -> None:
        """`learner tree(prune: CF)`: the one learner setting a behavior may choose, once."""
        for i, decl in enumerate(b.learners):
            if i > 0:
                self.error(
                    "E036",
                    f"'{b.name}' already has a 'learner' line",
                    decl.span,
                    hint=f"first at {b.learners[0].span}",
                )
            elif decl.learner.text != "tree":
                self.error(
                    "E036",
                    f"'{decl.learner}' is not a learner with settings; write 'learner tree(...)'",
                    decl.learner.span,
                )
            elif decl.option.text != "prune":
                self.error(
                    "E036",
                    f"tree has no setting '{decl.option}'"
                    + did_you_mean(decl.option.text, ["prune"]),
                    decl.option.span,
                    hint="'prune: CF' prunes the trees as C4.5 does, at confidence CF (0.25)",
                )
            elif not 0.0 < decl.value < 1.0:
                self.error(
                    "E036",
                    f"prune is a confidence factor between 0 and 1 (C4.5's default 0.25), "
                    f"not {decl.value:g}",
                    decl.span,
                )

    def _validate_reads(
        self, b: ast.BehaviorDecl, labels: dict[str, ast.StateDecl], features: set[str]
    ) -> dict[str, set[str]]:
        """`reads` lines: each names states of the behavior (not Done, which has no
        transitions), each state at most once, and features the behavior lists. Returns
        state -> the features it reads."""
        out: dict[str, set[str]] = {}
        first: dict[str, ast.Name] = {}
        for decl in b.reads:
            texts = set()
            for f in decl.features:
                text = str(f)
                if text not in features:
                    self.error(
                        "E035",
                        f"'reads' names '{text}', which '{b.name}' does not "
                        "list in 'features'" + did_you_mean(text, features),
                        f.span,
                    )
                elif text in texts:
                    self.error("E016", f"feature '{text}' is named twice in this 'reads'", f.span)
                texts.add(text)
            for state in decl.states:
                label = state.text
                if label == DONE:
                    self.error(
                        "E026",
                        "Done has no transitions, so it reads nothing",
                        state.span,
                        hint="name the states whose transitions read fewer features",
                    )
                elif label != START and label not in labels:
                    self.error(
                        "E026",
                        f"'{label}' is not a state of '{b.name}'"
                        + did_you_mean(label, [START, *labels]),
                        state.span,
                    )
                elif label in first:
                    self.error(
                        "E016",
                        f"state '{label}' already has a 'reads' line",
                        state.span,
                        hint=f"first at {first[label].span}",
                    )
                else:
                    first[label] = state
                    out[label] = texts & features
        return out

    def _validate_rule(
        self,
        b: ast.BehaviorDecl,
        rule: ast.Rule,
        labels: dict[str, ast.StateDecl],
        features: set[str],
        reads: set[str] | None = None,
    ) -> None:
        # Membership in the dict, not a list built per rule: linear in the rules.
        for end, start_ok in ((rule.source, True), (rule.target, False)):
            if end.text not in labels and not (start_ok and end.text == START):
                allowed = [START, *labels] if start_ok else list(labels)
                self.error(
                    "E026",
                    f"'{end}' is not a state of '{b.name}'" + did_you_mean(end.text, allowed),
                    end.span,
                    hint="Done must be listed in 'states' to be a target"
                    if end.text == DONE
                    else "",
                )
        if rule.condition is None:
            return
        for node, depth in walk_expr(rule.condition):
            if depth > MAX_EXPR_DEPTH:
                self.error(
                    "E034",
                    f"condition of '{rule.source} -> {rule.target}' is "
                    f"nested deeper than {MAX_EXPR_DEPTH}",
                    rule.span,
                )
                return
            if isinstance(node, ast.FeatureRef) and str(node.call) not in features:
                text = str(node.call)
                self.error(
                    "E030",
                    f"condition reads '{text}', which '{b.name}' does not list "
                    "in 'features'" + did_you_mean(text, features),
                    node.span,
                )
            elif (
                isinstance(node, ast.FeatureRef)
                and reads is not None
                and str(node.call) not in reads
            ):
                self.error(
                    "E035",
                    f"condition reads '{node.call}', but '{rule.source}' reads "
                    f"only {', '.join(sorted(reads))}",
                    node.span,
                    hint=f"add it to the 'reads' line of '{rule.source}'",
                )

    def controller_of(self, name: ast.Name) -> ast.ControllerDecl | None:
        """The controller a joint or group feature is `on`, or None after reporting E015."""
        ctl = self.p.controllers.get(name.text)
        if ctl is None:
            self.error(
                "E015",
                f"unknown controller '{name}'" + did_you_mean(name.text, self.p.controllers),
                name.span,
            )
        return ctl

    def _validate_joints(self) -> None:
        for j in self.p.joints.values():
            name = j.name.text
            self.graph.add_node(name, kind="joint")
            scope = self.params_of(j.params, f"'{name}'")
            ctl = self.controller_of(j.controller)
            if ctl is None:
                continue
            if len(j.members) != len(ctl.groups):
                self.error(
                    "E020",
                    f"joint behavior '{name}' has {len(j.members)} member(s) "
                    f"but controller '{ctl.name}' has {len(ctl.groups)} group(s)",
                    j.name.span,
                    hint="give one member per group, '_' to continue",
                )
            groups = sorted(ctl.groups, key=lambda g: g.index)
            for g, m in zip(groups, j.members, strict=False):
                if m.call is not None and self.p.owner_kind(g.type.text) is not None:
                    self.resolve_behavior(m.call, g.type.text, scope, name)
            self._validate_requirements(j, groups, scope)

    def _validate_requirements(
        self, j: ast.JointDecl, groups: list[ast.GroupDecl], scope: set[str]
    ) -> None:
        by_name = {g.name.text: i for i, g in enumerate(groups)}
        for r in j.requires:
            if r.group.text not in by_name:
                self.error(
                    "E031",
                    f"'{r.group}' is not a group of '{j.controller}'"
                    + did_you_mean(r.group.text, by_name),
                    r.group.span,
                )
                continue
            index = by_name[r.group.text]
            member = j.members[index] if index < len(j.members) else None
            uses = {a.value.text for a in member.call.args} if member and member.call else set()
            if r.param.text not in scope:
                self.error(
                    "E031",
                    f"'{r.param}' is not a parameter of '{j.name}'"
                    + did_you_mean(r.param.text, scope),
                    r.param.span,
                )
            elif r.param.text not in uses:
                self.error(
                    "E031",
                    f"the {r.group} member of '{j.name}' does not take '{r.param}'",
                    r.param.span,
                )
            self.check_value(r.target, set())

    def _validate_group_features(self) -> None:
        for gf in self.p.group_features.values():
            name = gf.name.text
            self.graph.add_node(name, kind="group feature")
            scope = self.params_of(gf.params, f"'{name}'")
            ctl = self.controller_of(gf.controller)
            if ctl is None:
                continue
            if gf.aggregator.text not in AGGREGATORS:
                self.error(
                    "E024",
                    f"unknown aggregator '{gf.aggregator}'"
                    + did_you_mean(gf.aggregator.text, AGGREGATORS),
                    gf.aggregator.span,
                    hint=f"aggregators are {', '.join(AGGREGATORS)}",
                )
            for g in self._scope_groups(gf, ctl):
                if self.p.owner_kind(g.type.text) is not None:
                    self.resolve_feature(gf.feature, g.type.text, scope, name)

    def _scope_groups(
        self, gf: ast.GroupFeatureDecl, ctl: ast.ControllerDecl
    ) -> list[ast.GroupDecl]:
        s = gf.scope
        if s.kind == "all":
            return list(ctl.groups)
        found = [
            g
            for g in ctl.groups
            if (g.index == s.index if s.kind == "index" else g.name.text == s.name)
        ]
        if not found:
            self.error(
                "E019",
                f"group {s} is outside controller '{ctl.name}', which has "
                f"group(s) {', '.join(f'{g.index} {g.name}' for g in ctl.groups)}",
                s.span,
            )
        return found[:1]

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
                ("feature", f.name.text, f.name.span) for f in b.features if f.name.text != DONE
            ]
        alias = self.p.aliases.get(name)
        if alias is not None:
            return [("behavior", alias.call.name.text, alias.call.name.span)]
        return []

    def _missing_for(self, behavior: str, agent: str) -> list[tuple[str, str]]:
        have = {p.name.text for p in self.p.agents[agent].primitives}
        return [(k, kind) for k, (kind, _) in self.needs(behavior).items() if k not in have]

    def _validate_primitive_needs(self) -> None:
        """A behavior handed to an agent type of another kind must find its primitives."""
        for b in self.p.hfas.values():
            if self.p.owner_kind(b.owner.text) != "agent":
                continue
            for s in b.states:
                self._check_needs(s.call, b.owner.text, f"agent type '{b.owner}'")
        for j in self.p.joints.values():
            ctl = self.p.controllers.get(j.controller.text)
            if ctl is None:
                continue
            for g, m in zip(sorted(ctl.groups, key=lambda g: g.index), j.members, strict=False):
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


def validate(program: Program) -> list[Diagnostic]:
    """Every error and warning of a loaded program, sorted by position."""
    return Validator(program).run()
