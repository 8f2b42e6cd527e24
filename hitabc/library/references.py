"""The second half of loading a library: every name one part of it uses is defined, with the
shape its user reads, and the behavior hierarchy is a finite tree of bounded size, so that a
library that loaded can be run, trained, explained and drawn."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import Any, TypeGuard

from hitabc.core.catalog import Catalog, PrimitiveKind
from hitabc.core.vocabulary import (
    AGGREGATORS,
    FEATURE_TYPES,
    FLAG_FEATURE_KINDS,
    OWNER_KINDS,
    SCOPES,
    STATE_KINDS,
    TARGET_RANKS,
)
from hitabc.library.slot_checks import MAX_REPORTED, SlotChecks, _is_int, _is_str_list, _r

# ---- what the runtime, the trainer and the renderers may rely on ---------------------------
#: Limits beyond which a library that is well formed would still exhaust the stack, memory
#: or time of the run (the runtime walks the hierarchy once per path through it).
MAX_HIERARCHY_DEPTH = 256
MAX_HIERARCHY_PATHS = 1_000_000
MAX_TEAM_NODES = 1_000_000
#: Group indices beyond this cannot be compared with the runtime's int64 arrays.
MAX_GROUP_INDEX = 2**31


def _names_one_of(value: Any, table: dict[str, Any]) -> TypeGuard[str]:
    """A name defined in `table` (a value that is no string, say a list, is no name)."""
    return isinstance(value, str) and value in table


def _is_bindings(value: Any) -> bool:
    return isinstance(value, dict) and all(isinstance(v, str) for v in value.values())


class ReferenceCheck(SlotChecks):
    """Checks that every name one part of a library uses is defined, with the shape its user
    reads, so that no KeyError, IndexError or TypeError can come out of a run, a training, an
    explanation or a drawing of a library that loaded. Problems are collected, phase by
    phase: a phase runs only when the ones it builds on found nothing."""

    def __init__(self, doc: dict[str, Any], catalog: Catalog | None) -> None:
        self.doc = doc
        self.strict = catalog is not None
        self.catalog = catalog or Catalog.builtin()
        self.problems: list[str] = []

    def fail(self, where: str, message: str) -> None:
        self.problems.append(f"{where}: {message}")

    def run(self) -> list[str]:
        for phase in (self.declarations, self.instances, self.hierarchy):
            phase()
            if self.problems:
                break
        return self.problems

    # -- declarations -------------------------------------------------------------------------
    def declarations(self) -> None:
        for name, t in self.doc["agent_types"].items():
            if (
                not isinstance(t, dict)
                or not _is_str_list(t.get("atomic"))
                or not _is_str_list(t.get("features"))
            ):
                self.fail(f"agent type '{name}'", "needs lists of 'atomic' and 'features' names")
        for name, c in self.doc["controllers"].items():
            self.controller(name, c)
        for name, t in self.doc["targets"].items():
            self.target(name, t)
        for t in self.doc["targets_used"]:
            if not isinstance(t, str) or t not in self.doc["targets"]:
                self.fail("targets_used", f"{_r(t)} is not a target of the library")
        for name, b in self.doc["behaviors"].items():
            self.behavior(name, b)
        self.tables()
        if not self.problems:
            self.controller_cycles()

    def controller(self, name: str, c: Any) -> None:
        where = f"controller '{name}'"
        if not isinstance(c, dict) or not isinstance(c.get("groups"), list):
            self.fail(where, "needs a list of groups")
            return
        for i, g in enumerate(c["groups"]):
            if not isinstance(g, dict) or g.get("index") != i or not _is_int(g.get("index")):
                self.fail(where, f"group {i} must be an object with index {i}")
                continue
            kind, type_ = g.get("type_kind"), g.get("type")
            if not isinstance(g.get("name"), str):
                self.fail(where, f"group {i} needs a name")
            if kind not in OWNER_KINDS or not _names_one_of(type_, self.owner_table(kind)):
                self.fail(where, f"group {i} is of an unknown type {_r(type_)} ({_r(kind)})")

    def controller_cycles(self) -> None:
        """A controller may not stand (even indirectly) under itself, and one team at one
        agent per group must stay a size a run can hold."""
        controllers = self.doc["controllers"]

        def subs(name: str) -> list[str]:
            return [
                g["type"] for g in controllers[name]["groups"] if g["type_kind"] == "controller"
            ]

        order, cycle = _children_first(controllers, subs)
        if cycle is not None:
            self.fail(f"controller '{cycle}'", "stands under itself")
            return
        size: dict[str, int] = {}
        for name in order:
            size[name] = 1 + sum(
                size[g["type"]] if g["type_kind"] == "controller" else 1
                for g in controllers[name]["groups"]
            )
            if size[name] > MAX_TEAM_NODES:
                self.fail(
                    f"controller '{name}'",
                    f"one team has {size[name]} agents and "
                    f"controllers at one agent per group; the limit is {MAX_TEAM_NODES}",
                )
                return

    def target(self, name: str, t: Any) -> None:
        where = f"target '{name}'"
        kind = t.get("kind") if isinstance(t, dict) else None
        if kind == "marker":
            if not isinstance(t.get("name"), str):
                self.fail(where, "a marker needs a name")
        elif kind == "closest":
            scope, rank, group = t.get("scope"), t.get("rank"), t.get("group")
            if scope not in SCOPES:
                self.fail(where, f"unknown scope {_r(scope)}")
            if not _is_int(rank) or rank not in TARGET_RANKS:
                self.fail(where, f"rank must be 1 or 2, not {_r(rank)}")
            if scope == "group" and not (_is_int(group) and 0 <= group < MAX_GROUP_INDEX):
                self.fail(where, f"group must be a group index, not {_r(group)}")
        elif kind not in ("self", "associated"):
            self.fail(where, f"unknown target kind {_r(kind)}")

    def behavior(self, name: str, b: Any) -> None:
        where = f"behavior '{name}'"
        if not isinstance(b, dict):
            self.fail(where, "must be an object")
            return
        states, features, types = b.get("states"), b.get("features"), b.get("feature_types")
        kind = b.get("owner_kind")
        if kind not in OWNER_KINDS or not _names_one_of(b.get("owner"), self.owner_table(kind)):
            self.fail(where, f"unknown owner {_r(b.get('owner'))} ({_r(kind)})")
        owners = b.get("owners", [b.get("owner")])
        if not _is_str_list(owners) or not all(
            _names_one_of(o, self.owner_table(kind)) for o in owners
        ):
            self.fail(where, f"unknown owners {_r(owners)}")
        if not _is_str_list(states) or not states or len(set(states)) != len(states):
            self.fail(where, "states must be a list of distinct names")
            return
        if b.get("start") not in states:
            self.fail(where, f"start state {_r(b.get('start'))} is not one of its states")
        if (
            not _is_str_list(features)
            or not isinstance(types, list)
            or len(types) != len(features)
            or any(t not in FEATURE_TYPES for t in types)
        ):
            self.fail(
                where,
                "needs a list of features and one feature type (angle, flag, number) for each",
            )
            return
        if not _is_str_list(b.get("params")):
            self.fail(where, "params must be a list of names")
        calls = b.get("state_calls")
        if not isinstance(calls, dict) or not all(isinstance(v, str) for v in calls.values()):
            self.fail(where, "state_calls must map states to text")
        reads = b.get("reads", {})
        if not isinstance(reads, dict) or not all(
            s in states and s != "Done" and _is_str_list(fs) and fs and set(fs) <= set(features)
            for s, fs in reads.items()
        ):
            self.fail(where, "reads must map its states to lists of its features")
        slots = b.get("transitions")
        if not isinstance(slots, dict):
            self.fail(where, "transitions must be an object")
            return
        for state, slot in slots.items():
            if state not in states:
                self.fail(where, f"transitions for '{state}', which is not one of its states")
            self.slot(f"{where}, state '{state}'", slot, states, len(features))

    def tables(self) -> None:
        """The tables only renderers, the trainer and explain read."""
        doc = self.doc
        for name, a in (
            doc.get("aliases", {}).items() if isinstance(doc.get("aliases"), dict) else ()
        ):
            if not (
                isinstance(a, dict)
                and isinstance(a.get("base"), str)
                and _is_str_list(a.get("params"))
                and isinstance(a.get("bindings"), dict)
            ):
                self.fail(f"alias '{name}'", "needs a base, params and bindings")
        if "aliases" in doc and not isinstance(doc["aliases"], dict):
            self.fail("aliases", "must be an object")
        for name, j in doc["joints"].items():
            if not (
                isinstance(j, dict)
                and _names_one_of(j.get("controller"), doc["controllers"])
                and _is_str_list(j.get("params"))
                and isinstance(j.get("members"), list)
                and all(m is None or isinstance(m, str) for m in j["members"])
                and isinstance(j.get("requires", []), list)
            ):
                self.fail(f"joint '{name}'", "needs a known controller, params and members")
        for name, g in doc["group_features"].items():
            if not (
                isinstance(g, dict)
                and _names_one_of(g.get("controller"), doc["controllers"])
                and g.get("aggregator") in AGGREGATORS
                and _is_str_list(g.get("params"))
            ):
                self.fail(f"group feature '{name}'", "needs a known controller and aggregator")
        training = doc.get("training", {})
        samples = training.get("samples", {}) if isinstance(training, dict) else None
        if not isinstance(samples, dict) or not all(
            _is_int(per) or (isinstance(per, dict) and all(map(_is_int, per.values())))
            for per in samples.values()
        ):
            self.fail("training", "must be an object whose samples count per behavior (and state)")
        if not _is_str_list(doc.get("sources", [])):
            self.fail("sources", "must be a list of file names")

    # -- instances ----------------------------------------------------------------------------
    def instances(self) -> None:
        for i, inst in enumerate(self.doc["instances"]):
            self.instance(f"instances[{i}] ({_r(inst.get('name'))})", inst)
            if len(self.problems) > MAX_REPORTED:
                return

    def owner_table(self, kind: Any) -> dict[str, Any]:
        return self.doc["agent_types"] if kind == "agent" else self.doc["controllers"]

    def instance(self, where: str, inst: dict[str, Any]) -> None:
        owner, kind = inst.get("owner"), inst.get("owner_kind")
        if not isinstance(inst.get("name"), str):
            self.fail(where, "needs a name")
        if kind not in OWNER_KINDS or not _names_one_of(owner, self.owner_table(kind)):
            self.fail(where, f"unknown owner {_r(owner)} ({_r(kind)})")
            return
        names = [s["name"] for s in inst["states"]]
        if not names or not all(isinstance(n, str) for n in names) or len(set(names)) != len(names):
            self.fail(where, "states must have distinct names, at least one")
            return
        if not _is_bindings(inst.get("bindings")):
            self.fail(where, "bindings must map parameters to targets")
        behavior = inst.get("behavior")
        base = self.doc["behaviors"].get(behavior) if behavior else None
        if base is None and (
            [s["kind"] for s in inst["states"]] != ["start", "atomic"]
            or kind != "agent"
            or inst["features"]
        ):
            self.fail(
                where,
                "an instance of no behavior is a bare atomic member: a start "
                "state and one atomic state of a basic agent, without features",
            )
        if base is not None:
            owners = base.get("owners") or [base["owner"]]
            if owner not in owners or base["owner_kind"] != kind:
                self.fail(
                    where,
                    f"belongs to {owner}, but behavior '{behavior}' to {', '.join(owners)}",
                )
            if names != base["states"]:
                self.fail(where, f"states {names} are not those of '{behavior}'")
            if len(inst["features"]) != len(base["features"]):
                self.fail(
                    where,
                    f"has {len(inst['features'])} features, but "
                    f"'{behavior}' declares {len(base['features'])}",
                )
        for s in inst["states"]:
            self.state(f"{where}, state '{s['name']}'", s, owner, kind)
        for j, f in enumerate(inst["features"]):
            self.feature(f"{where}, feature {j}", f, owner, kind)

    def state(self, where: str, s: dict[str, Any], owner: str, kind: str) -> None:
        sk = s["kind"]
        if sk not in STATE_KINDS:
            self.fail(where, f"unknown state kind {_r(sk)}")
        elif sk == "atomic":
            if kind != "agent":
                self.fail(where, "only basic agents have atomic states")
                return
            self.primitive(where, s.get("primitive"), s.get("targets"), owner, "atomic")
            self.numbers(where, s.get("primitive"), s.get("numbers"))
        elif sk == "behavior":
            child = self.doc["instances"][s["instance"]]
            if not self.can_run(child, owner, kind):
                self.fail(
                    where,
                    f"runs instance {s['instance']} of another owner ({_r(child.get('owner'))})",
                )
        elif sk == "joint":
            self.joint_state(where, s, owner, kind)

    def joint_state(self, where: str, s: dict[str, Any], owner: str, kind: str) -> None:
        if kind != "controller":
            self.fail(where, "only controllers have joint states")
            return
        if not _names_one_of(s.get("joint"), self.doc["joints"]):
            self.fail(where, f"unknown joint behavior {_r(s.get('joint'))}")
        if not _is_bindings(s.get("bindings")):
            self.fail(where, "bindings must map parameters to targets")
        groups = self.doc["controllers"][owner]["groups"]
        members = s.get("members")
        if not isinstance(members, list) or len(members) != len(groups):
            self.fail(where, f"must direct each of the {len(groups)} groups of '{owner}'")
            return
        for g, m in zip(groups, members, strict=True):
            if m is None or m == "done":
                continue
            member = self.doc["instances"][m]
            if not self.can_run(member, g["type"], g["type_kind"]):
                self.fail(
                    where,
                    f"directs group {g['index']} ({g['type']}) to instance {m} "
                    f"of {_r(member.get('owner'))}",
                )

    def can_run(self, child: dict[str, Any], owner: str, kind: str) -> bool:
        """Whether `owner` may run instance `child`: its own, or, for basic agents, one of an
        agent type whose primitives it all has (one it extends, say)."""
        other, other_kind = child.get("owner"), child.get("owner_kind")
        if (other, other_kind) == (owner, kind):
            return True
        if kind != "agent" or other_kind != "agent":
            return False
        types = self.doc["agent_types"]
        if not isinstance(other, str) or other not in types:
            return False
        mine, theirs = types[owner], types[other]
        return set(theirs["atomic"]) <= set(mine["atomic"]) and set(theirs["features"]) <= set(
            mine["features"]
        )

    def primitive(self, where: str, name: Any, targets: Any, owner: str, kind: str) -> None:
        """An atomic behavior or feature primitive of agent type `owner` on its targets."""
        declared = self.doc["agent_types"][owner]["atomic" if kind == "atomic" else "features"]
        if not isinstance(name, str) or name not in declared:
            self.fail(
                where,
                f"{_r(name)} is not {'an atomic' if kind == 'atomic' else 'a feature'}"
                f" of agent type '{owner}'",
            )
            return
        if not _is_str_list(targets) or any(t not in self.doc["targets"] for t in targets):
            self.fail(where, f"'{name}' needs a list of known targets, not {_r(targets)}")
            return
        spec = self.catalog.get(name)
        wanted = PrimitiveKind.ATOMIC if kind == "atomic" else PrimitiveKind.FEATURE
        if spec is None:
            if self.strict:
                self.fail(
                    where,
                    f"primitive '{name}' is not known here; name the module that "
                    "defines it with --primitives",
                )
        elif spec.kind is not wanted:
            self.fail(where, f"'{name}' is {spec.kind.value}, not {wanted.value}")
        elif spec.arity != len(targets):
            self.fail(where, f"'{name}' takes {spec.arity} target(s), not {len(targets)}")

    def numbers(self, where: str, name: Any, numbers: Any) -> None:
        """A primitive's numeric arguments: one per numeric parameter, each in its range."""
        spec = self.catalog.get(name) if isinstance(name, str) else None
        given = list(numbers or ())
        if spec is None or not all(isinstance(v, int | float) for v in given):
            return  # an unknown primitive or a non-number was reported already
        bad = [n.describe() for n, v in zip(spec.numbers, given, strict=False) if n.out_of_range(v)]
        if len(given) != len(spec.numbers) or bad:
            wanted = "; ".join(n.describe() for n in spec.numbers) or "none"
            self.fail(where, f"'{name}' takes the number(s) {wanted}, not {_r(given)}")

    def feature(self, where: str, f: Any, owner: str, kind: str) -> None:
        fk = f.get("kind") if isinstance(f, dict) else None
        if fk in FLAG_FEATURE_KINDS:
            return
        if fk == "primitive" and kind == "agent":
            self.primitive(where, f.get("primitive"), f.get("targets"), owner, "feature")
            self.numbers(where, f.get("primitive"), f.get("numbers"))
        elif fk == "group" and kind == "controller":
            self.group_feature(where, f, owner)
        else:
            self.fail(
                where,
                f"a feature of a{'n agent' if kind == 'agent' else ' controller'}"
                f" cannot be of kind {_r(fk)}",
            )

    def group_feature(self, where: str, f: dict[str, Any], owner: str) -> None:
        groups = self.doc["controllers"][owner]["groups"]
        wanted, per = f.get("groups"), f.get("per_group")
        if f.get("aggregator") not in AGGREGATORS:
            self.fail(where, f"unknown aggregator {_r(f.get('aggregator'))}")
        if (
            not isinstance(wanted, list)
            or not isinstance(per, dict)
            or not all(_is_int(g) and 0 <= g < len(groups) and str(g) in per for g in wanted)
        ):
            self.fail(
                where,
                f"groups must be group indices of '{owner}', each with its feature in per_group",
            )
            return
        for g in wanted:
            group = groups[g]
            self.feature(f"{where}, group {g}", per[str(g)], group["type"], group["type_kind"])

    # -- the hierarchy ------------------------------------------------------------------------
    def hierarchy(self) -> None:
        """Behavior states form a hierarchy without cycles, of a depth and size a run can
        walk."""
        instances = self.doc["instances"]
        children = [
            [s["instance"] for s in inst["states"] if s["kind"] == "behavior"] for inst in instances
        ]
        order, cycle = _children_first(range(len(instances)), children.__getitem__)
        if cycle is not None:
            self.fail(f"instances[{cycle}] ({_r(instances[cycle]['name'])})", "contains itself")
            return
        depth = [0] * len(instances)
        paths = [0] * len(instances)  # the calls a walk of the hierarchy from here makes
        for i in order:
            depth[i] = 1 + max((depth[c] for c in children[i]), default=0)
            paths[i] = min(1 + sum(paths[c] for c in children[i]), MAX_HIERARCHY_PATHS + 1)
        if max(depth, default=0) > MAX_HIERARCHY_DEPTH:
            self.fail(
                "instances",
                f"the behavior hierarchy is {max(depth)} levels deep; the "
                f"limit is {MAX_HIERARCHY_DEPTH}",
            )
        elif sum(paths) > MAX_HIERARCHY_PATHS:
            self.fail(
                "instances",
                f"the behavior hierarchy has more than {MAX_HIERARCHY_PATHS} paths through it",
            )


_END = object()


def _children_first(
    roots: Iterable[Any], children: Callable[[Any], list[Any]]
) -> tuple[list[Any], Any]:
    """Every node reachable from `roots`, each after all its children, without recursion;
    and a node on a cycle, or None when there is none."""
    order: list[Any] = []
    state: dict[Any, bool] = {}  # False: on the current path; True: finished
    for root in roots:
        if root in state:
            continue
        state[root] = False
        stack = [(root, iter(children(root)))]
        while stack:
            node, rest = stack[-1]
            child = next(rest, _END)
            if child is _END:
                state[node] = True
                order.append(node)
                stack.pop()
            elif child not in state:
                state[child] = False
                stack.append((child, iter(children(child))))
            elif state[child] is False:
                return order, child
    return order, None
