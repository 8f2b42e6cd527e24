"""Semantic validation of a Program: a row of small `_validate_<rule>` checks that collect
every error and lint with its source span, and the dependency graph they share."""

from __future__ import annotations

from hitabc.core.errors import Diagnostic
from hitabc.core.names import did_you_mean
from hitabc.core.vocabulary import AGGREGATORS, DONE, START
from hitabc.model.declaration_checks import DeclarationChecks
from hitabc.model.graph import DiGraph
from hitabc.model.hierarchy_checks import walk_expr
from hitabc.model.program import Program
from hitabc.syntax import ast

MAX_EXPR_DEPTH = 100


class Validator(DeclarationChecks):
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
        owners = self._owner_list(b.all_owners(), f"'{name}'", agents_ok=len(b.all_owners()) == 1)
        if not owners:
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
            for owner in owners:
                self.resolve_behavior(s.call, owner, scope, name)
        feature_texts: set[str] = set()
        for f in b.features:
            text = str(f)
            if text in feature_texts:
                self.error("E016", f"feature '{text}' is listed twice in '{name}'", f.span)
            feature_texts.add(text)
            for owner in owners:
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

    def _owner_list(self, names: tuple[ast.Name, ...], what: str, agents_ok: bool) -> list[str]:
        """The known owners after `for` or `on`, each once. Several owners must all be
        controllers (E046): a behavior of agents is shared by the primitives it needs."""
        out: list[str] = []
        for n in names:
            kind = self.p.owner_kind(n.text)
            if n.text in out:
                self.error("E046", f"'{n}' is listed twice as an owner of {what}", n.span)
            elif kind is None:
                known = [*self.p.agents, *self.p.controllers] if agents_ok else self.p.controllers
                self.error(
                    "E015",
                    ("unknown agent type or controller" if agents_ok else "unknown controller")
                    + f" '{n}'"
                    + did_you_mean(n.text, known),
                    n.span,
                )
            elif kind == "agent" and not agents_ok:
                self.error(
                    "E046",
                    f"'{n}' is an agent type; only controllers share {what} by listing",
                    n.span,
                    hint="an agent behavior runs on every agent type that has the "
                    "primitives it needs: declare it for one",
                )
            else:
                out.append(n.text)
        # With an agent type among several owners, what the behavior may run is unclear.
        return out if all(self.p.owner_kind(n.text) != "agent" for n in names) or agents_ok else []

    def _validate_joints(self) -> None:
        for j in self.p.joints.values():
            name = j.name.text
            self.graph.add_node(name, kind="joint")
            scope = self.params_of(j.params, f"'{name}'")
            named = self._named_members(j)
            for owner in self._owner_list(j.all_controllers(), f"'{name}'", agents_ok=False):
                ctl = self.p.controllers[owner]
                if named:
                    self._check_member_names(j, ctl)
                elif len(j.members) != len(ctl.groups):
                    self.error(
                        "E020",
                        f"joint behavior '{name}' has {len(j.members)} member(s) "
                        f"but controller '{ctl.name}' has {len(ctl.groups)} group(s)",
                        j.name.span,
                        hint="give one member per group, '_' to continue",
                    )
                for g, m in self.p.joint_members(j, owner):
                    if m.call is not None and self.p.owner_kind(g.type.text) is not None:
                        self.resolve_behavior(m.call, g.type.text, scope, name)
                self._validate_requirements(j, ctl, scope)

    def _named_members(self, j: ast.JointDecl) -> bool:
        """Members are all positional or all named (`Group: Behavior`), each group once."""
        if not j.named:
            return False
        seen: set[str] = set()
        for m in j.members:
            if m.group is None:
                self.error(
                    "E046",
                    f"joint behavior '{j.name}' names its members' groups, but not that of "
                    f"'{m.call if m.call is not None else '_'}'",
                    m.span,
                    hint="write 'Group: Behavior' for each group it directs; leave out the "
                    "groups that continue",
                )
            elif m.group.text in seen:
                self.error("E016", f"group '{m.group}' has two members in '{j.name}'", m.group.span)
            else:
                seen.add(m.group.text)
        return True

    def _check_member_names(self, j: ast.JointDecl, ctl: ast.ControllerDecl) -> None:
        names = [g.name.text for g in ctl.groups]
        for m in j.members:
            if m.group is not None and m.group.text not in names:
                self.error(
                    "E019",
                    f"'{m.group}' is not a group of controller '{ctl.name}', which has "
                    f"{', '.join(names)}" + did_you_mean(m.group.text, names),
                    m.group.span,
                )

    def _validate_requirements(
        self, j: ast.JointDecl, ctl: ast.ControllerDecl, scope: set[str]
    ) -> None:
        members = {g.name.text: m for g, m in self.p.joint_members(j, ctl.name.text)}
        names = [g.name.text for g in ctl.groups]
        for r in j.requires:
            if r.group.text not in names:
                self.error(
                    "E031",
                    f"'{r.group}' is not a group of '{ctl.name}'"
                    + did_you_mean(r.group.text, names),
                    r.group.span,
                )
                continue
            member = members.get(r.group.text)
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
            owners = self._owner_list(gf.all_controllers(), f"'{name}'", agents_ok=False)
            if not owners:
                continue
            if gf.aggregator.text not in AGGREGATORS:
                self.error(
                    "E024",
                    f"unknown aggregator '{gf.aggregator}'"
                    + did_you_mean(gf.aggregator.text, AGGREGATORS),
                    gf.aggregator.span,
                    hint=f"aggregators are {', '.join(AGGREGATORS)}",
                )
            for owner in owners:
                for g in self._scope_groups(gf, self.p.controllers[owner]):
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


def validate(program: Program) -> list[Diagnostic]:
    """Every error and warning of a loaded program, sorted by position."""
    return Validator(program).run()
