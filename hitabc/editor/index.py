"""Where every name of a checked program is defined and used: the lookups behind hover, go to
definition, find references, rename and the outline. Built from the AST of a CheckResult, so
an editor sees the same program `hitabc validate` checks."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass, field

from hitabc.core.catalog import Catalog, PrimitiveKind
from hitabc.core.errors import Span
from hitabc.core.vocabulary import DONE, START
from hitabc.model import Program
from hitabc.syntax import ast

#: What a name refers to: ("global", name) for the one namespace of agents, targets,
#: behaviors, controllers, joints and group features; ("prim", name) for a primitive;
#: ("param", owner, name); ("state", behavior, label); ("group", name) for a controller's
#: group; ("builtin", name) for Done, Start and the aggregators.
Key = tuple[str, ...]


@dataclass(frozen=True)
class Occurrence:
    """One name in the source: the symbol it names, whether it defines it, and for a state
    named in a rule or a `reads` line the state's declaration."""

    span: Span
    key: Key
    is_def: bool = False
    state_decl: Span | None = None


@dataclass
class SymbolIndex:
    program: Program
    occurrences: list[Occurrence] = field(default_factory=list)
    by_file: dict[str, list[Occurrence]] = field(default_factory=dict)
    defs: dict[Key, list[Occurrence]] = field(default_factory=dict)

    # -- lookups --------------------------------------------------------------------------
    def at(self, file: str, line: int, col: int) -> Occurrence | None:
        """The name at a 1-based line and column (a cursor just after a name counts)."""
        best = None
        for occ in self.by_file.get(file, ()):
            s = occ.span
            if (
                s.line == line
                and s.col <= col <= s.end_col
                and (best is None or (occ.is_def and not best.is_def) or s.col == col)
            ):
                best = occ
        return best

    def definitions(self, key: Key) -> list[Occurrence]:
        return self.defs.get(key, [])

    def references(self, key: Key) -> list[Occurrence]:
        return [o for o in self.occurrences if o.key == key]

    def decl_of(self, key: Key) -> ast.Decl | ast.PrimDecl | None:
        p = self.program
        if key[0] == "global":
            for table in (
                p.agents,
                p.targets,
                p.hfas,
                p.aliases,
                p.controllers,
                p.joints,
                p.group_features,
            ):
                if key[1] in table:
                    return table[key[1]]
        if key[0] == "prim":
            for agent in p.agents.values():
                for prim in agent.primitives:
                    if prim.name.text == key[1]:
                        return prim
        return None


class _Builder:
    def __init__(self, program: Program) -> None:
        self.p = program
        self.index = SymbolIndex(program)
        self.prims = {prim.name.text for a in program.agents.values() for prim in a.primitives}
        self.groups = {g.name.text for c in program.controllers.values() for g in c.groups}

    def add(
        self, span: Span, key: Key, is_def: bool = False, state_decl: Span | None = None
    ) -> None:
        if span.line <= 0:
            return
        occ = Occurrence(span, key, is_def, state_decl)
        self.index.occurrences.append(occ)
        self.index.by_file.setdefault(span.file, []).append(occ)
        if is_def:
            self.index.defs.setdefault(key, []).append(occ)

    # -- names ----------------------------------------------------------------------------
    def callee(self, name: str) -> Key:
        if name == DONE:
            return ("builtin", DONE)
        p = self.p
        if any(
            name in t
            for t in (
                p.hfas,
                p.aliases,
                p.joints,
                p.group_features,
                p.agents,
                p.controllers,
                p.targets,
            )
        ):
            return ("global", name)
        if name in self.prims or p.catalog.get(name) is not None:
            return ("prim", name)
        return ("global", name)

    def value(self, name: ast.Name, owner: str, scope: set[str]) -> None:
        key: Key = ("param", owner, name.text) if name.text in scope else ("global", name.text)
        self.add(name.span, key)

    def call(self, call: ast.Call, owner: str, scope: set[str]) -> None:
        self.add(call.name.span, self.callee(call.name.text))
        for arg in call.args:
            self.value(arg.value, owner, scope)

    def params(self, owner: str, params: tuple[ast.Name, ...]) -> set[str]:
        for prm in params:
            self.add(prm.span, ("param", owner, prm.text), is_def=True)
        return {prm.text for prm in params}

    # -- declarations ---------------------------------------------------------------------
    def build(self) -> SymbolIndex:
        for src in self.p.files:
            for decl in src.decls:
                self.decl(decl)
        return self.index

    def decl(self, d: ast.Decl) -> None:
        if isinstance(d, ast.TransitionsFor):
            self.add(d.name.span, ("global", d.name.text))
            b = self.p.hfas.get(d.name.text)
            states = self.states_of(b) if b else {}
            for rule in d.rules:
                self.rule(d.name.text, rule, states, {q.text for q in b.params} if b else set())
            return
        self.add(d.name.span, ("global", d.name.text), is_def=True)
        if isinstance(d, ast.AgentDecl):
            if d.parent is not None:
                self.add(d.parent.span, ("global", d.parent.text))
            for prim in d.primitives:
                self.add(prim.name.span, ("prim", prim.name.text), is_def=True)
        elif isinstance(d, ast.TargetDecl):
            g = d.expr.group
            if isinstance(g, ast.Name):
                self.add(g.span, ("group", g.text))
        elif isinstance(d, ast.BehaviorDecl):
            self.behavior(d)
        elif isinstance(d, ast.AliasDecl):
            scope = self.params(d.name.text, d.params)
            self.call(d.call, d.name.text, scope)
        elif isinstance(d, ast.ControllerDecl):
            for group in d.groups:
                self.add(group.name.span, ("group", group.name.text), is_def=True)
                self.add(group.type.span, ("global", group.type.text))
        elif isinstance(d, ast.JointDecl):
            name = d.name.text
            scope = self.params(name, d.params)
            for c in d.all_controllers():
                self.add(c.span, ("global", c.text))
            for m in d.members:
                if m.group is not None:
                    self.add(m.group.span, ("group", m.group.text))
                if m.call is not None:
                    self.call(m.call, name, scope)
            for r in d.requires:
                self.add(r.group.span, ("group", r.group.text))
                self.value(r.param, name, scope)
                self.add(r.target.span, ("global", r.target.text))
        elif isinstance(d, ast.GroupFeatureDecl):
            name = d.name.text
            scope = self.params(name, d.params)
            for c in d.all_controllers():
                self.add(c.span, ("global", c.text))
            if d.scope.kind == "name":
                s = d.scope.span
                self.add(s, ("group", d.scope.name))
            self.add(d.aggregator.span, ("builtin", d.aggregator.text))
            self.call(d.feature, name, scope)

    @staticmethod
    def states_of(b: ast.BehaviorDecl) -> dict[str, ast.StateDecl]:
        return {s.label.text: s for s in b.states}

    def state_key(self, behavior: str, state: ast.StateDecl) -> Key:
        """A state written as a bare call is named by what it runs: renaming that behavior
        renames the state too."""
        if state.label.span == state.call.name.span:
            return self.callee(state.call.name.text)
        return ("state", behavior, state.label.text)

    def behavior(self, b: ast.BehaviorDecl) -> None:
        name = b.name.text
        scope = self.params(name, b.params)
        for o in b.all_owners():
            self.add(o.span, ("global", o.text))
        states = self.states_of(b)
        for s in b.states:
            if s.label.span != s.call.name.span:
                self.add(s.label.span, ("state", name, s.label.text), is_def=True)
            self.call(s.call, name, scope)
        for f in b.features:
            self.call(f, name, scope)
        for r in b.reads:
            for n in r.states:
                self.state_ref(name, n, states)
            for f in r.features:
                self.call(f, name, scope)
        if b.start is not None:
            self.state_ref(name, b.start, states)
        for rule in b.rules:
            self.rule(name, rule, states, scope)

    def state_ref(self, behavior: str, n: ast.Name, states: dict[str, ast.StateDecl]) -> None:
        if n.text == START:
            self.add(n.span, ("builtin", START))
            return
        s = states.get(n.text)
        if s is None:
            self.add(n.span, ("state", behavior, n.text))
        else:
            self.add(n.span, self.state_key(behavior, s), state_decl=s.label.span)

    def rule(
        self, behavior: str, rule: ast.Rule, states: dict[str, ast.StateDecl], scope: set[str]
    ) -> None:
        self.state_ref(behavior, rule.source, states)
        self.state_ref(behavior, rule.target, states)
        if rule.condition is not None:
            for node in _walk(rule.condition):
                if isinstance(node, ast.FeatureRef):
                    self.call(node.call, behavior, scope)


def _walk(expr: ast.Expr) -> Iterator[ast.Expr]:
    stack = [expr]
    while stack:
        node = stack.pop()
        yield node
        if isinstance(node, ast.Binary):
            stack += [node.right, node.left]
        elif isinstance(node, ast.Unary):
            stack.append(node.operand)


def build_index(program: Program) -> SymbolIndex:
    return _Builder(program).build()


# ---- descriptions (hover) -------------------------------------------------------------------


def _params(params: tuple[ast.Name, ...]) -> str:
    return f"({', '.join(p.text for p in params)})" if params else ""


def signature(decl: object) -> str:
    """The declaring line of a declaration, as the formatter writes it."""
    if isinstance(decl, ast.BehaviorDecl):
        owners = ", ".join(o.text for o in decl.all_owners())
        return f"behavior {decl.name}{_params(decl.params)} for {owners}"
    if isinstance(decl, ast.AliasDecl):
        return f"behavior {decl.name}{_params(decl.params)} = {decl.call}"
    if isinstance(decl, ast.JointDecl):
        members = ", ".join(
            ("_" if m.call is None else str(m.call)) if m.group is None else f"{m.group}: {m.call}"
            for m in decl.members
        )
        ons = ", ".join(c.text for c in decl.all_controllers())
        return f"joint {decl.name}{_params(decl.params)} on {ons} = ({members})"
    if isinstance(decl, ast.GroupFeatureDecl):
        return (
            f"group feature {decl.name}{_params(decl.params)} "
            f"on {', '.join(c.text for c in decl.all_controllers())} = "
            f"({decl.scope}, {decl.aggregator}, {decl.feature})"
        )
    if isinstance(decl, ast.TargetDecl):
        return f"target {decl.name} = {decl.expr}"
    if isinstance(decl, ast.AgentDecl):
        return f"agent {decl.name}" + (f" extends {decl.parent}" if decl.parent else "")
    if isinstance(decl, ast.ControllerDecl):
        return f"controller {decl.name}"
    if isinstance(decl, ast.PrimDecl):
        return f"{decl.kind} {decl.name}{_params(decl.params)}"
    return ""


def comment_above(text: str, line: int) -> str:
    """The `#` comment lines directly above a 1-based line, without the marks."""
    lines = text.split("\n")
    out: list[str] = []
    i = line - 2
    while 0 <= i < len(lines) and lines[i].lstrip().startswith("#"):
        out.append(lines[i].lstrip()[1:].strip())
        i -= 1
    return " ".join(reversed(out))


def _body(decl: object) -> list[str]:
    """What a declaration holds, in the lines the formatter writes."""
    code: list[str] = []
    if isinstance(decl, ast.BehaviorDecl):
        code.append(
            "states   "
            + ", ".join(
                str(s.call) if s.label.span == s.call.name.span else f"{s.label} = {s.call}"
                for s in decl.states
            )
        )
        if decl.features:
            code.append("features " + ", ".join(str(f) for f in decl.features))
        code += [
            f"reads    {', '.join(n.text for n in r.states)}: "
            f"{', '.join(str(f) for f in r.features)}"
            for r in decl.reads
        ]
    elif isinstance(decl, ast.ControllerDecl):
        code += [f"    group {g.index} {g.name}: {g.type}" for g in decl.groups]
    elif isinstance(decl, ast.AgentDecl):
        for k in ("atomic", "feature"):
            names = [f"{q.name}{_params(q.params)}" for q in decl.primitives if q.kind == k]
            if names:
                code.append(f"    {k} " + ", ".join(names))
    return code


def _local(index: SymbolIndex, key: Key) -> tuple[list[str], list[str]] | str:
    """Code and notes of a builtin, parameter, group or state; a string when that is all."""
    p = index.program
    kind, name = key[0], key[-1]
    if kind == "builtin":
        if name == DONE:
            return (
                "**Done**: built in. As a state, the behavior has finished; as a feature, "
                "1 when the current sub-behavior has reached its Done state, else 0."
            )
        if name == START:
            return "**Start**: the implicit initial state of every behavior."
        return f"**{name}**: aggregator of a group feature."
    if kind == "param":
        return f"parameter `{name}` of `{key[1]}`"
    code: list[str] = []
    notes: list[str] = []
    if kind == "group":
        for c in p.controllers.values():
            for g in c.groups:
                if g.name.text == name:
                    code.append(f"group {g.index} {g.name}: {g.type}")
                    notes.append(f"of controller `{c.name}`")
    elif kind == "state":
        b = p.hfas.get(key[1])
        s = next((s for s in b.states if s.label.text == name), None) if b else None
        if s is None:
            return f"state `{name}` (not declared in `{key[1]}`)"
        code.append(f"{s.label} = {s.call}")
        notes.append(f"state of `{key[1]}`")
    return code, notes


def describe(
    index: SymbolIndex, key: Key, sources: dict[str, str], catalog: Catalog, here: str = ""
) -> str:
    """Markdown for a hover: the declaration, what it holds, and the comment above it.
    Files are named relative to the folder of `here` (the file being edited)."""
    kind, name = key[0], key[-1]
    local = _local(index, key)
    if isinstance(local, str):
        return local
    code, notes = local
    decl = index.decl_of(key) if kind in ("global", "prim") else None
    if decl is not None:
        code += [signature(decl), *_body(decl)]
        span = decl.name.span
        if not isinstance(decl, ast.PrimDecl):
            above = comment_above(sources.get(span.file, ""), span.line)
            notes += [above] if above else []
            where = os.path.relpath(span.file, os.path.dirname(here)) if here else span.file
            notes.append(f"defined in `{where}` line {span.line}")
    spec = catalog.get(name) if kind == "prim" else None
    if spec is not None:
        if decl is None:
            code.append(
                f"{spec.kind.value} {name}" + (f"({', '.join(spec.params)})" if spec.params else "")
            )
        notes.append(spec.doc)
        if spec.kind is PrimitiveKind.FEATURE and spec.units:
            notes.append(f"units: {spec.units}")
        notes.append(f"primitive {spec.kind.value} (docs/primitives.md)")
    if not code and not notes:
        return f"`{name}`: not defined"
    return "```hitab\n" + "\n".join(code) + "\n```\n\n" + "\n\n".join(notes)


def document_symbols(
    src: ast.SourceFile,
) -> Iterator[tuple[str, str, Span, Span, list[tuple[str, Span]]]]:
    """(name, kind, whole span, name span, children (name, span)) of each declaration."""
    kinds = {
        ast.AgentDecl: "agent",
        ast.TargetDecl: "target",
        ast.BehaviorDecl: "behavior",
        ast.AliasDecl: "alias",
        ast.ControllerDecl: "controller",
        ast.JointDecl: "joint",
        ast.GroupFeatureDecl: "group feature",
        ast.TransitionsFor: "transitions",
        ast.ScenarioDecl: "scenario",
    }
    for d in src.decls:
        children: list[tuple[str, Span]] = []
        if isinstance(d, ast.BehaviorDecl):
            children = [(s.label.text, s.span) for s in d.states]
        elif isinstance(d, ast.ControllerDecl):
            children = [(g.name.text, g.span) for g in d.groups]
        elif isinstance(d, ast.AgentDecl):
            children = [(q.name.text, q.span) for q in d.primitives]
        name = f"transitions for {d.name}" if isinstance(d, ast.TransitionsFor) else d.name.text
        yield name, kinds[type(d)], d.span, d.name.span, children
