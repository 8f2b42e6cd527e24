"""The compile phase: bind every parameter through the hierarchy, specialise each behavior
per binding (an *instance*), check joint-behavior requirements for parameter conflicts, and
emit the compiled library as plain data (see docs/library-format.md)."""

from __future__ import annotations

from collections import deque
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

from hitabc.compiler.declarations import behavior_json, declaration_tables, joint_json
from hitabc.core import vocabulary
from hitabc.core.catalog import PrimitiveKind
from hitabc.core.errors import CompileError, Diagnostic, Span
from hitabc.core.version import __version__
from hitabc.core.vocabulary import BUILTIN_FEATURES, DONE, START
from hitabc.model.program import Program
from hitabc.syntax import ast

Env = dict[str, str]  # parameter name -> global target name


@dataclass
class _Instance:
    key: tuple[str, tuple[tuple[str, str], ...]]
    data: dict[str, Any]


@dataclass
class Compiler:
    program: Program
    diags: list[Diagnostic] = field(default_factory=list)
    instances: list[_Instance] = field(default_factory=list)
    _ids: dict[tuple[str, tuple[tuple[str, str], ...]], int] = field(default_factory=dict)
    _reported: set[tuple[str, ...]] = field(default_factory=set)
    # Instances numbered but not built yet: building them from a worklist rather than by
    # recursion lets a hierarchy be deeper than Python's stack.
    _pending: deque[tuple[_Instance, ast.BehaviorDecl, Env, str]] = field(default_factory=deque)

    # -- entry points ----------------------------------------------------------------------
    def default_entries(self) -> list[str]:
        """Every behavior that can run without arguments: parameterless HFAs and aliases."""
        p = self.program
        names = [n for n, b in p.hfas.items() if not b.params]
        names += [n for n, a in p.aliases.items() if not a.params]
        # A behavior several controllers share is an entry on each of them, as `B@C`.
        names += [p.entry_key(n, o) for n in list(names) for o in p.behavior_owners(n)]
        return sorted(set(names))

    def compile(self, entries: Iterable[str] | None = None) -> dict[str, Any]:
        from hitabc.compiler.scenarios import scenario_entries

        entry_ids: dict[str, int] = {}
        wanted = list(entries) if entries is not None else self.default_entries()
        if entries is None:  # every scenario's entry (an alias with parameters bound, say)
            wanted += [e for e in scenario_entries(self) if e not in wanted]
        for name in wanted:
            iid = self.instantiate_entry(name)
            if iid is not None:
                entry_ids[name] = iid
            self.build_pending()
        if self.diags:
            raise CompileError(self.diags)
        return self.emit(entry_ids)

    def instantiate_entry(
        self, name: str, env: Env | None = None, owner: str | None = None
    ) -> int | None:
        p = self.program
        asked = name
        if "@" in name and owner is None:  # `B@C`: B run on controller C
            name, _, owner = name.partition("@")
        params = p.behavior_params(name)
        if (
            params is None
            or name in p.joints
            or name == DONE
            or (owner is not None and owner not in p.behavior_owners(name))
        ):
            self.error(
                "E043",
                f"'{asked}' is not a behavior that can be compiled as an entry"
                + (f" (it runs on {', '.join(p.behavior_owners(name))})" if owner else ""),
                Span("<command line>", 0, 0),
            )
            return None
        env = dict(env or {})
        missing = [q for q in params if q not in env]
        if missing:
            decl = p.hfas.get(name) or p.aliases.get(name)
            span = decl.name.span if decl is not None else Span("<command line>", 0, 0)
            self.error(
                "E040",
                f"parameter(s) {', '.join(missing)} of '{name}' are unbound at the top",
                span,
                hint=f"bind them with an alias, e.g. 'behavior My{name} = {name}("
                + ", ".join(f"{q}: Goal" for q in missing)
                + ")'",
            )
            return None
        return self.instantiate(name, env, owner)

    # -- binding --------------------------------------------------------------------------
    def error(self, code: str, message: str, span: Span, hint: str = "") -> None:
        self.diags.append(Diagnostic(code, message, span, hint=hint))

    def bind(self, call: ast.Call, params: tuple[str, ...], env: Env) -> Env | None:
        """The callee's environment: each of its parameters bound to a global target."""
        out: Env = {}
        positional = [a for a in call.args if a.key is None]
        pairs = list(zip(params, positional, strict=False))
        pairs += [(a.key.text, a) for a in call.args if a.key is not None]
        ok = True
        for param, arg in pairs:
            value = arg.value.text
            if value in env:
                out[param] = env[value]
            elif value in self.program.targets:
                out[param] = value
            else:
                self.error(
                    "E040",
                    f"'{value}' is unbound here",
                    arg.value.span,
                    hint="bind the enclosing behavior's parameter where it is used",
                )
                ok = False
        return out if ok else None

    def resolve_alias(self, name: str, env: Env) -> tuple[str, Env] | None:
        """Follow bound aliases down to the HFA they rename, composing the bindings."""
        p = self.program
        while name in p.aliases:
            alias = p.aliases[name]
            base = alias.call.name.text
            params = p.behavior_params(base) or ()
            bound = self.bind(alias.call, params, env)
            if bound is None:
                return None
            name, env = base, bound
        return name, env

    def instantiate(self, name: str, env: Env, owner: str | None = None) -> int | None:
        """The instance of a behavior with these bindings. A behavior several controllers
        share has one instance per owner (`owner`, its first when not given): the joint
        members and group features it reaches are that controller's groups."""
        resolved = self.resolve_alias(name, env)
        if resolved is None:
            return None
        name, env = resolved
        b = self.program.hfas[name]
        owners = [o.text for o in b.all_owners()]
        owner = owner if owner in owners else owners[0]
        bindings = tuple((q.text, env[q.text]) for q in b.params)
        key = (name, bindings + ((("@", owner),) if len(owners) > 1 else ()))
        if key in self._ids:
            return self._ids[key]
        iid = len(self.instances)
        self._ids[key] = iid
        inst = _Instance(key, {})
        self.instances.append(inst)
        self._pending.append((inst, b, env, owner))
        return iid

    def build_pending(self) -> None:
        while self._pending:
            inst, b, env, owner = self._pending.popleft()
            inst.data = self.build_instance(b, env, self._ids[inst.key], owner)

    def build_instance(self, b: ast.BehaviorDecl, env: Env, iid: int, owner: str) -> dict[str, Any]:
        states = [{"name": START, "kind": "start"}]
        for s in b.states:
            states.append({"name": s.label.text, **self.state_action(s.call, owner, env)})
        features = [{"label": str(f), **self.feature_spec(f, owner, env)} for f in b.features]
        args = ", ".join(f"{q}={v}" for q, v in env.items())
        name = f"{b.name}({args})" if args else b.name.text
        return {
            "id": iid,
            "name": f"{name}@{owner}" if len(b.all_owners()) > 1 else name,
            "behavior": b.name.text,
            "owner": owner,
            "owner_kind": self.program.owner_kind(owner),
            "bindings": dict(env),
            "states": states,
            "features": features,
        }

    def state_action(self, call: ast.Call, owner: str, env: Env) -> dict[str, Any]:
        p = self.program
        name = call.name.text
        if name == DONE:
            return {"kind": "done"}
        atomics = p.agent_primitives(owner, PrimitiveKind.ATOMIC)
        if name in atomics:
            bound = self.bind(call, tuple(q.text for q in atomics[name].params), env) or {}
            return {
                "kind": "atomic",
                "primitive": name,
                "targets": [bound.get(q.text, "") for q in atomics[name].params],
            }
        if name in p.joints:
            return self.joint_action(call, env, owner)
        params = p.behavior_params(name) or ()
        callee_env = self.bind(call, params, env)
        iid = self.instantiate(name, callee_env, owner) if callee_env is not None else None
        return {"kind": "behavior", "instance": iid if iid is not None else -1}

    def joint_action(self, call: ast.Call, env: Env, owner: str) -> dict[str, Any]:
        """A joint state of controller `owner`: one member per group of that controller, in
        group order (None: the group continues)."""
        p = self.program
        j = p.joints[call.name.text]
        jenv = self.bind(call, tuple(q.text for q in j.params), env) or {}
        self.check_requirements(j, jenv, call, owner)
        members: list[int | str | None] = [None] * len(p.controllers[owner].groups)
        for g, m in p.joint_members(j, owner):
            if m.call is not None and m.call.name.text == DONE:
                members[g.index] = "done"
            elif m.call is not None:
                members[g.index] = self.member_instance(m.call, g.type.text, jenv)
        return {"kind": "joint", "joint": j.name.text, "bindings": dict(jenv), "members": members}

    def member_instance(self, call: ast.Call, group_type: str, jenv: Env) -> int | str | None:
        """A joint member is a behavior of the group's type; a bare atomic becomes a one-state
        instance so the runtime only ever directs agents to instances."""
        atomics = self.program.agent_primitives(group_type, PrimitiveKind.ATOMIC)
        name = call.name.text
        if name in atomics:
            bound = self.bind(call, tuple(q.text for q in atomics[name].params), jenv) or {}
            return self.atomic_instance(
                name, group_type, [bound.get(q.text, "") for q in atomics[name].params]
            )
        callee_env = self.bind(call, self.program.behavior_params(name) or (), jenv)
        return self.instantiate(name, callee_env, group_type) if callee_env is not None else None

    def atomic_instance(self, prim: str, owner: str, targets: list[str]) -> int:
        key = (f"atomic:{prim}", tuple((str(i), t) for i, t in enumerate(targets)))
        if key in self._ids:
            return self._ids[key]
        iid = len(self.instances)
        self._ids[key] = iid
        label = f"{prim}({', '.join(targets)})" if targets else prim
        self.instances.append(
            _Instance(
                key,
                {
                    "id": iid,
                    "name": label,
                    "behavior": None,
                    "owner": owner,
                    "owner_kind": "agent",
                    "bindings": {},
                    "features": [],
                    "states": [
                        {"name": START, "kind": "start"},
                        {"name": prim, "kind": "atomic", "primitive": prim, "targets": targets},
                    ],
                },
            )
        )
        return iid

    def feature_spec(self, call: ast.Call, owner: str, env: Env) -> dict[str, Any]:
        p = self.program
        name = call.name.text
        if name in BUILTIN_FEATURES:
            return {"kind": BUILTIN_FEATURES[name]}
        if p.owner_kind(owner) == "agent":
            feats = p.agent_primitives(owner, PrimitiveKind.FEATURE)
            params = tuple(q.text for q in feats[name].params)
            bound = self.bind(call, params, env) or {}
            return {
                "kind": "primitive",
                "primitive": name,
                "targets": [bound.get(q, "") for q in params],
            }
        gf = p.group_features[name]
        bound = self.bind(call, tuple(q.text for q in gf.params), env) or {}
        ctl = p.controllers[owner]  # a group feature shared by several: this owner's groups
        groups = [
            g
            for g in sorted(ctl.groups, key=lambda g: g.index)
            if gf.scope.kind == "all" or g.index == gf.scope.index or g.name.text == gf.scope.name
        ]
        # The inner feature is read by every agent (or sub-controller) of those groups.
        inner = {g.index: self.feature_spec(gf.feature, g.type.text, bound) for g in groups}
        return {
            "kind": "group",
            "group_feature": name,
            "aggregator": gf.aggregator.text,
            "groups": [g.index for g in groups],
            "per_group": {str(i): spec for i, spec in inner.items()},
        }

    # -- parameter conflicts ---------------------------------------------------------------
    def check_requirements(self, j: ast.JointDecl, jenv: Env, use: ast.Call, owner: str) -> None:
        pairs = self.program.joint_members(j, owner)
        by_name = {g.name.text: (g, m) for g, m in pairs}
        for r in j.requires:
            bound = jenv.get(r.param.text)
            if bound is None or bound == r.target.text or r.group.text not in by_name:
                continue
            g, m0 = by_name[r.group.text]
            member = m0.call
            assert member is not None
            sharing = [
                f"{og.name} ({m.call.name})"
                for og, m in pairs
                if m.call is not None
                and og is not g
                and any(a.value.text == r.param.text for a in m.call.args)
            ]
            tag = (j.name.text, r.param.text, g.name.text, bound, str(use.span))
            if tag in self._reported:
                continue
            self._reported.add(tag)
            others = f", shared with {', '.join(sharing)}" if sharing else ""
            self.error(
                "E042",
                f"parameter conflict in joint behavior '{j.name}': {r.param} is bound to "
                f"'{bound}' here{others}, but the {g.name} member '{member.name}' (group "
                f"{g.index}) needs {r.param} = {r.target}",
                use.span,
                hint=self.conflict_fix(j, g, member, jenv),
            )

    def conflict_fix(self, j: ast.JointDecl, g: ast.GroupDecl, member: ast.Call, jenv: Env) -> str:
        p = self.program
        params = p.behavior_params(member.name.text) or ()
        wanted = {r.param.text: r.target.text for r in j.requires if r.group.text == g.name.text}
        args = dict(zip(params, (a.value.text for a in member.args if a.key is None), strict=False))
        args.update({a.key.text: a.value.text for a in member.args if a.key is not None})
        binds = []
        for q in params:
            value = args.get(q, q)
            binds.append(f"{q}: {wanted.get(value, jenv.get(value, value))}")
        alias = f"{member.name}For{g.name}"
        # The alias takes no arguments, so the group's requirements no longer apply (E031).
        reqs = [
            f"{r.group}.{r.param} = {r.target}" for r in j.requires if r.group.text == g.name.text
        ]
        return (
            f"resolve it with a bound alias: 'behavior {alias} = {member.name}("
            f"{', '.join(binds)})', use {alias} as the {g.name} member of {j.name}, and "
            f"drop the requirement{'s' if len(reqs) > 1 else ''} '{', '.join(reqs)}'"
        )

    # -- emit -----------------------------------------------------------------------------
    def emit(self, entry_ids: dict[str, int]) -> dict[str, Any]:
        p = self.program
        from hitabc.compiler.scenarios import compile_scenarios, test_targets

        instances = [i.data for i in self.instances]
        # A behavior instantiated exactly once may also be run by its own name.
        counts: dict[str, list[int]] = {}
        for i in instances:
            if i["behavior"]:
                counts.setdefault(i["behavior"], []).append(i["id"])
        entries = dict(entry_ids)
        for name, ids in counts.items():
            if len(ids) == 1:
                entries.setdefault(name, ids[0])
        # The scenarios whose entries were compiled (all of them, unless entries were chosen).
        scenarios = compile_scenarios(self, set(entries))
        used = {t for i in instances for t in _targets_of(i)}
        for sc in scenarios.values():
            for key in ("success", "failure"):
                if sc[key] is not None:
                    used |= test_targets(sc[key]["test"])
        used_targets = sorted(used)
        return {
            "format": vocabulary.LIBRARY_FORMAT,
            "schema_version": vocabulary.LIBRARY_SCHEMA_VERSION,
            "kind": "compiled",
            "hitabc_version": __version__,
            "sources": [f.path for f in p.files],
            **declaration_tables(p),
            "targets": {n: self.target_json(t.expr) for n, t in sorted(p.targets.items())},
            "targets_used": used_targets,
            "target_kinds": sorted(
                {_kind_of(self.target_json(p.targets[t].expr)) for t in used_targets}
            ),
            "behaviors": {n: behavior_json(p, b) for n, b in sorted(p.hfas.items())},
            "joints": {n: joint_json(j) for n, j in sorted(p.joints.items())},
            "entries": dict(sorted(entries.items())),
            "instances": instances,
            **({"scenarios": scenarios} if scenarios else {}),
        }

    def target_json(self, expr: ast.TargetExpr) -> dict[str, Any]:
        if expr.kind == "marker":
            return {"kind": "marker", "name": expr.marker}
        if expr.kind in ("self", "associated"):
            return {"kind": expr.kind}
        out: dict[str, Any] = {"kind": "closest", "scope": expr.scope, "rank": expr.rank}
        if expr.scope == "group":
            group = expr.group
            if isinstance(group, ast.Name):
                found = [self.program.group_index(c, group.text) for c in self.program.controllers]
                group = next(g for g in found if g is not None)
            out["group"] = group
        return out


def _targets_of(inst: dict[str, Any]) -> set[str]:
    out: set[str] = set()
    for s in inst["states"]:
        out.update(t for t in s.get("targets", ()) if t)
        out.update(s.get("bindings", {}).values())
    stack = list(inst["features"])
    while stack:
        f = stack.pop()
        out.update(t for t in f.get("targets", ()) if t)
        stack.extend(f.get("per_group", {}).values())
    return out


def _kind_of(expr: dict[str, Any]) -> str:
    if expr["kind"] == "marker":
        return f'marker "{expr["name"]}"'
    if expr["kind"] != "closest":
        return expr["kind"]
    scope = f"group {expr['group']}" if expr["scope"] == "group" else expr["scope"]
    return f"{'closest' if expr['rank'] == 1 else 'second_closest'}({scope})"


def compile_program(program: Program, entries: Iterable[str] | None = None) -> dict[str, Any]:
    """Compile a validated program; raise CompileError with every binding problem."""
    return Compiler(program).compile(entries)
