"""The declaration tables of a library: agent types, controllers, aliases and group
features, as the spec declares them (docs/library-format.md). They are read for names and
shapes; only the instances say what runs."""

from __future__ import annotations

from typing import Any

from hitabc.model.program import Program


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
