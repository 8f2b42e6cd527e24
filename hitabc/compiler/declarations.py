"""The declaration tables of a library: agent types, controllers, aliases, group features,
behaviors and joint behaviors, as the spec declares them (docs/library-format.md). They are
read for names and shapes, and a behavior's for its transition slots; only the instances say
what runs."""

from __future__ import annotations

from typing import Any

from hitabc.compiler.conditions import condition_to_json
from hitabc.core.vocabulary import BUILTIN_FEATURES, DONE, START
from hitabc.model.program import Program
from hitabc.syntax import ast


def declaration_tables(p: Program) -> dict[str, Any]:
    """The `agent_types`, `controllers`, `aliases` and `group_features` of a library."""
    return {
        "agent_types": {
            n: {
                "atomic": [x.name.text for x in p.all_primitives(n) if x.kind == "atomic"],
                "features": [x.name.text for x in p.all_primitives(n) if x.kind == "feature"],
            }
            for n, a in sorted(p.agents.items())
        },
        "controllers": {
            n: {
                "groups": [
                    {
                        "index": g.index,
                        "name": g.name.text,
                        "type": g.type.text,
                        "type_kind": p.owner_kind(g.type.text),
                    }
                    for g in sorted(c.groups, key=lambda g: g.index)
                ]
            }
            for n, c in sorted(p.controllers.items())
        },
        "aliases": {
            n: {
                "base": a.call.name.text,
                "params": [q.text for q in a.params],
                "bindings": {
                    str(x.key or q): x.value.text
                    for q, x in zip(
                        p.behavior_params(a.call.name.text) or (), a.call.args, strict=False
                    )
                },
            }
            for n, a in sorted(p.aliases.items())
        },
        "group_features": {
            n: {
                "controller": g.controller.text,
                **(
                    {"controllers": [c.text for c in g.all_controllers()]}
                    if len(g.all_controllers()) > 1
                    else {}
                ),
                "params": [q.text for q in g.params],
                "scope": str(g.scope),
                "aggregator": g.aggregator.text,
                "feature": str(g.feature),
            }
            for n, g in sorted(p.group_features.items())
        },
    }


def behavior_json(p: Program, b: ast.BehaviorDecl) -> dict[str, Any]:
    labels = [START] + [s.label.text for s in b.states]
    features = [str(f) for f in b.features]
    transitions: dict[str, Any] = {}
    by_source: dict[str, list[ast.Rule]] = {}  # one pass over the rules, not one per state
    for r in b.rules:
        by_source.setdefault(r.source.text, []).append(r)
    for label in labels:
        if label == DONE:
            continue  # Done returns to the start state at once; it has no transitions
        if b.has_transitions:
            rules = [
                {
                    "to": r.target.text,
                    "when": condition_to_json(r.condition, features)
                    if r.condition is not None
                    else None,
                }
                for r in by_source.get(label, [])
            ]
            transitions[label] = {"source": "authored", "rules": rules}
        else:
            transitions[label] = {"source": "learn"}
    owners = [o.text for o in b.all_owners()]
    return {
        "owner": b.owner.text,
        **({"owners": owners} if len(owners) > 1 else {}),
        "owner_kind": p.owner_kind(b.owner.text),
        "params": [q.text for q in b.params],
        "start": b.start.text if b.start else START,
        "states": labels,
        "state_calls": {s.label.text: str(s.call) for s in b.states},
        "features": features,
        "feature_types": [feature_type(p, f, b.owner.text) for f in b.features],
        "transitions": transitions,
        **(
            {"reads": {s.text: [str(f) for f in r.features] for r in b.reads for s in r.states}}
            if b.reads
            else {}
        ),
        **({"learner": {"learner": "tree", "prune": b.learners[0].value}} if b.learners else {}),
    }


def feature_type(p: Program, call: ast.Call, owner: str) -> str:
    """'angle' (degrees that wrap at +-180), 'flag' (0 or 1) or 'number': learners treat
    angles so that a split is not fooled by the wrap."""
    name = call.name.text
    if name in BUILTIN_FEATURES:
        return "flag"
    gf = p.group_features.get(name)
    if gf is not None and p.owner_kind(owner) == "controller":
        ctl = p.controllers[owner]
        inner = {
            feature_type(p, gf.feature, g.type.text)
            for g in ctl.groups
            if gf.scope.kind == "all" or g.index == gf.scope.index or g.name.text == gf.scope.name
        }
        kind = inner.pop() if len(inner) == 1 else "number"
        if gf.aggregator.text in ("Range", "Sum", "Variation") and kind != "number":
            return "number"
        return kind
    spec = p.catalog.get(name)
    if spec is None:
        return "number"
    if spec.units.startswith("degrees") and "-180" in spec.units:
        return "angle"
    return "flag" if spec.units.startswith("0 or 1") else "number"


def joint_json(j: ast.JointDecl) -> dict[str, Any]:
    controllers = [c.text for c in j.all_controllers()]
    return {
        "controller": j.controller.text,
        **({"controllers": controllers} if len(controllers) > 1 else {}),
        **(
            {"member_groups": [m.group.text if m.group else "" for m in j.members]}
            if j.named
            else {}
        ),
        "params": [q.text for q in j.params],
        "members": [str(m.call) if m.call else None for m in j.members],
        "requires": [
            {"group": r.group.text, "param": r.param.text, "target": r.target.text}
            for r in j.requires
        ],
    }
