"""The program model: every declaration of a spec and its includes in one namespace, with
symbol tables by kind and a dependency graph."""

from __future__ import annotations

from dataclasses import dataclass, field

from hitabc.core.catalog import Catalog, PrimitiveKind
from hitabc.core.vocabulary import DONE
from hitabc.model.graph import DiGraph
from hitabc.syntax import ast


@dataclass
class Program:
    """All declarations of a spec, by kind. Names are unique across behaviors and joints."""

    catalog: Catalog
    files: list[ast.SourceFile] = field(default_factory=list)
    root_files: set[str] = field(default_factory=set)
    agents: dict[str, ast.AgentDecl] = field(default_factory=dict)
    targets: dict[str, ast.TargetDecl] = field(default_factory=dict)
    hfas: dict[str, ast.BehaviorDecl] = field(default_factory=dict)
    aliases: dict[str, ast.AliasDecl] = field(default_factory=dict)
    controllers: dict[str, ast.ControllerDecl] = field(default_factory=dict)
    joints: dict[str, ast.JointDecl] = field(default_factory=dict)
    group_features: dict[str, ast.GroupFeatureDecl] = field(default_factory=dict)
    #: scenarios have a namespace of their own: a scenario may share its entry's name
    scenarios: dict[str, ast.ScenarioDecl] = field(default_factory=dict)
    graph: DiGraph = field(default_factory=DiGraph)

    # -- lookups ------------------------------------------------------------------------
    def owner_kind(self, name: str) -> str | None:
        """'agent' or 'controller' for an owner name, else None."""
        if name in self.agents:
            return "agent"
        if name in self.controllers:
            return "controller"
        return None

    def agent_primitives(self, agent: str, kind: PrimitiveKind) -> dict[str, ast.PrimDecl]:
        wanted = kind.value  # read once: an enum member's .value is slow in a hot loop
        return {p.name.text: p for p in self.all_primitives(agent) if p.kind == wanted}

    def agent_lineage(self, agent: str) -> list[ast.AgentDecl]:
        """The agent type and the types it extends, itself first; a cycle or an unknown
        parent ends the chain (both are reported as E045 and E015)."""
        out: list[ast.AgentDecl] = []
        decl = self.agents.get(agent)
        while decl is not None and decl not in out:
            out.append(decl)
            decl = self.agents.get(decl.parent.text) if decl.parent is not None else None
        return out

    def all_primitives(self, agent: str) -> list[ast.PrimDecl]:
        """The primitives of an agent type, its own and those it inherits (`extends`): an
        inherited primitive first, then the type's own; one declared again keeps its place."""
        out: dict[str, ast.PrimDecl] = {}
        for decl in reversed(self.agent_lineage(agent)):
            for prim in decl.primitives:
                out.setdefault(prim.name.text, prim)
        return list(out.values())

    def behavior_params(self, name: str) -> tuple[str, ...] | None:
        """Parameter names of a behavior-like name (HFA, alias, joint), or None."""
        for table in (self.hfas, self.aliases, self.joints):
            if name in table:
                return tuple(p.text for p in table[name].params)
        if name == DONE:
            return ()
        return None

    def behavior_owner(self, name: str) -> str | None:
        """The agent type or controller a behavior runs on (an alias: its base's owner)."""
        seen: set[str] = set()
        # A loop rather than recursion: a chain of aliases may be longer than the stack.
        while name in self.aliases and name not in seen:
            seen.add(name)
            name = self.aliases[name].call.name.text
        if name in self.hfas:
            return self.hfas[name].owner.text
        if name in self.joints:
            return self.joints[name].controller.text
        return None

    def behavior_owners(self, name: str) -> tuple[str, ...]:
        """Every owner a behavior (an alias: its base) runs on: several controllers may
        share a controller behavior or a joint behavior (docs/language.md, Reuse)."""
        seen: set[str] = set()
        while name in self.aliases and name not in seen:
            seen.add(name)
            name = self.aliases[name].call.name.text
        if name in self.hfas:
            return tuple(n.text for n in self.hfas[name].all_owners())
        if name in self.joints:
            return tuple(n.text for n in self.joints[name].all_controllers())
        return ()

    def joint_members(
        self, joint: ast.JointDecl, controller: str
    ) -> list[tuple[ast.GroupDecl, ast.Member]]:
        """The member of a joint behavior for each group of `controller` it directs, in
        group order: by position, or by group name for named members (a group a named
        joint does not name continues). Groups or members without a partner are left out."""
        ctl = self.controllers.get(controller)
        if ctl is None:
            return []
        groups = sorted(ctl.groups, key=lambda g: g.index)
        if not joint.named:
            return list(zip(groups, joint.members, strict=False))
        by_name = {m.group.text: m for m in joint.members if m.group is not None}
        return [(g, by_name[g.name.text]) for g in groups if g.name.text in by_name]

    def entry_key(self, name: str, owner: str | None = None) -> str:
        """The library's entry name of a behavior run on `owner`: `B@C` for a behavior
        several controllers share, else its name."""
        owners = self.behavior_owners(name)
        if len(owners) < 2:
            return name
        return f"{name}@{owner if owner in owners else owners[0]}"

    def scenario_owner(self, sc: ast.ScenarioDecl) -> str | None:
        """The owner a scenario's entry runs on: `entry B on C`, else B's (first) owner."""
        if sc.entry is None:
            return None
        if sc.entry_owner is not None:
            return sc.entry_owner.text
        return self.behavior_owner(sc.entry.text)

    def group_index(self, controller: str, ref: str) -> int | None:
        decl = self.controllers.get(controller)
        if decl is None:
            return None
        for g in decl.groups:
            if g.name.text == ref:
                return g.index
        return None

    def behavior_names(self) -> list[str]:
        return sorted({*self.hfas, *self.aliases, *self.joints})

    def feature_names(self) -> list[str]:
        names = {DONE, *self.group_features}
        for a in self.agents.values():
            names |= {p.name.text for p in a.primitives if p.kind == "feature"}
        return sorted(names)
