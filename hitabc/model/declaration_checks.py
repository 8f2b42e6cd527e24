"""The per-declaration checks of a Program's validation: reserved names, agents,
controllers and targets, and the calls every later check resolves (arguments, behavior and
feature references). The Validator (hitabc.model.validate) builds on them."""

from __future__ import annotations

from hitabc.core.catalog import PrimitiveKind
from hitabc.core.names import did_you_mean
from hitabc.core.vocabulary import BUILTIN_FEATURES, DONE, RESERVED_STATES
from hitabc.model.hierarchy_checks import HierarchyChecks
from hitabc.syntax import ast

RESERVED = RESERVED_STATES


class DeclarationChecks(HierarchyChecks):
    """Checks of single declarations and of the calls in them."""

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
            if agent.parent is not None:
                self._validate_extends(agent, agent.parent)

    def _validate_extends(self, agent: ast.AgentDecl, parent: ast.Name) -> None:
        """`agent X extends Y`: Y a known agent type, no cycle, and nothing X declares that
        it inherits already."""
        name = parent.text
        if name not in self.p.agents:
            if name in self.p.controllers:
                self.error(
                    "E045",
                    f"'{name}' is a controller; agent type '{agent.name}' can only "
                    "extend an agent type",
                    parent.span,
                )
                return
            self.error(
                "E015",
                f"unknown agent type '{name}'" + did_you_mean(name, self.p.agents),
                parent.span,
            )
            return
        lineage = self.p.agent_lineage(name)
        if agent in lineage:
            chain = " -> ".join([agent.name.text, *(d.name.text for d in lineage)])
            self.error(
                "E045",
                f"agent type '{agent.name}' extends itself: {chain}",
                parent.span,
                hint="an agent type cannot inherit from itself, directly or through others",
            )
            return
        inherited = {p.name.text: p for p in self.p.all_primitives(name)}
        for prim in agent.primitives:
            base = inherited.get(prim.name.text)
            if base is not None:
                self.error(
                    "E016",
                    f"'{agent.name}' inherits '{prim.name}' from '{name}'; it is declared "
                    "again here",
                    prim.name.span,
                    hint=f"inherited from {base.span}; drop it here",
                )

    def _validate_primitive_decl(
        self, agent: ast.AgentDecl, prim: ast.PrimDecl, seen: set[str]
    ) -> None:
        name = prim.name.text
        if name in seen:
            self.error(
                "E016", f"'{name}' is declared twice for agent type '{agent.name}'", prim.name.span
            )
        seen.add(name)
        if name in BUILTIN_FEATURES:
            self.error("E032", f"'{name}' is built in; do not declare it", prim.name.span)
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
        found = (
            self._agent_candidates(call, owner, scope, params)
            if kind == "agent"
            else self._controller_candidates(call, owner, params)
        )
        if found is None:  # reported
            return
        candidates = found
        if params is None:
            self.error(
                "E012",
                f"unknown behavior '{name}'" + did_you_mean(name, candidates),
                call.name.span,
            )
            return
        self.edge(user, name, call.name.span)
        self.check_args(call, params, scope, f"'{name}'")

    def _agent_candidates(
        self, call: ast.Call, owner: str, scope: set[str], params: tuple[str, ...] | None
    ) -> list[str] | None:
        """For a call run by an agent type: what it might have meant (for an unknown name),
        or None once the call is checked or reported as what it is."""
        name = call.name.text
        atomics = self.p.agent_primitives(owner, PrimitiveKind.ATOMIC)
        if name in atomics:
            self.check_args(call, tuple(p.text for p in atomics[name].params), scope, f"'{name}'")
            return None
        if name in self.p.joints:
            self.error(
                "E029",
                f"'{name}' is a joint behavior; only a controller can run "
                f"it, not agent type '{owner}'",
                call.name.span,
            )
            return None
        sub_owner = self.p.behavior_owner(name)
        if params is not None and sub_owner in self.p.controllers:
            self.error(
                "E029",
                f"'{name}' runs on controller '{sub_owner}', not on agent type '{owner}'",
                call.name.span,
            )
            return None
        spec = self.p.catalog.get(name)
        if params is None and spec is not None and spec.kind is PrimitiveKind.ATOMIC:
            self.error(
                "E021",
                f"agent type '{owner}' does not declare the atomic behavior '{name}'",
                call.name.span,
                hint=f"add '{name}' to the 'atomic' line of agent {owner}",
            )
            return None
        return [*atomics, *self.p.hfas, *self.p.aliases]

    def _controller_candidates(
        self, call: ast.Call, owner: str, params: tuple[str, ...] | None
    ) -> list[str] | None:
        """For a call run by a controller: as _agent_candidates."""
        name = call.name.text
        if params is not None:
            owners = self.p.behavior_owners(name)
            # An unknown owner was reported where it was declared (E015).
            known = [o for o in owners if self.p.owner_kind(o) is not None]
            if owners and owner not in owners and known:
                shared = name in self.p.joints or self.p.owner_kind(known[0]) == "controller"
                self.error(
                    "E029",
                    f"'{name}' runs on {', '.join(repr(o) for o in owners)}, "
                    f"not on controller '{owner}'",
                    call.name.span,
                    hint=f"share it: list '{owner}' after "
                    f"'{'on' if name in self.p.joints else 'for'}' in '{name}'"
                    if shared
                    else "",
                )
                return None
        elif self._is_any_atomic(name):
            self.error(
                "E029",
                f"'{name}' is an atomic behavior of agents; controller "
                f"'{owner}' runs joint behaviors",
                call.name.span,
                hint="wrap it in a joint behavior",
            )
            return None
        return [*self.p.joints, *self.p.hfas, *self.p.aliases]

    def _is_any_atomic(self, name: str) -> bool:
        spec = self.p.catalog.get(name)
        return spec is not None and spec.kind is PrimitiveKind.ATOMIC

    def resolve_feature(self, call: ast.Call, owner: str, scope: set[str], user: str) -> None:
        """A feature read by a behavior or a group feature on `owner`."""
        name = call.name.text
        if name in BUILTIN_FEATURES:
            self.check_args(call, (), scope, f"'{name}'")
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
                ons = [c.text for c in gf.all_controllers()]
                if owner not in ons:
                    self.error(
                        "E022",
                        f"group feature '{name}' is defined on "
                        f"{', '.join(repr(c) for c in ons)}, not on '{owner}'",
                        call.name.span,
                        hint=f"share it: list '{owner}' after 'on' in '{name}'",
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
            candidates = [
                n
                for n, g in self.p.group_features.items()
                if owner in {c.text for c in g.all_controllers()}
            ]
        self.error(
            "E013", f"unknown feature '{name}'" + did_you_mean(name, candidates), call.name.span
        )
