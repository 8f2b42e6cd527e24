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
        decl = self.agents.get(agent)
        if decl is None:
            return {}
        wanted = kind.value  # read once: an enum member's .value is slow in a hot loop
        return {p.name.text: p for p in decl.primitives if p.kind == wanted}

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
