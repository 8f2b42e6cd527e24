"""The `scenarios` section of a library (docs/library-format.md): its shape and every name it
uses, checked so that building a world and judging a run from a loaded library cannot fail
on a malformed scenario."""

from __future__ import annotations

import math
from typing import Any

from hitabc.core.catalog import Catalog
from hitabc.core.vocabulary import AGGREGATORS, BINARY_OPS, UNARY_OPS
from hitabc.library.references import ReferenceCheck

QUANTIFIERS = ("all", "any", "count")
ARRANGEMENTS = ("random", "grid", "line")
EDGES = ("walled", "toroidal")
MAX_TEST_NODES = 10_000


def _num(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _point(v: Any) -> bool:
    return isinstance(v, list) and len(v) == 2 and all(_num(x) for x in v)


def _box(v: Any) -> bool:
    return isinstance(v, list) and len(v) == 4 and all(_num(x) for x in v)


def check_scenarios(doc: dict[str, Any], catalog: Catalog | None = None) -> list[str]:
    """Problems of doc['scenarios'] as 'where: what' lines; none when it is absent."""
    section = doc.get("scenarios")
    if section is None:
        return []
    if not isinstance(section, dict):
        return ["scenarios: must be an object of scenario name -> scenario"]
    problems: list[str] = []
    refs = ReferenceCheck(doc, catalog)
    for name, sc in section.items():
        where = f"scenario '{name}'"
        if not isinstance(sc, dict):
            problems.append(f"{where}: must be an object")
            continue
        problems += _check_one(doc, refs, where, sc)
    return problems + refs.problems


def _check_one(
    doc: dict[str, Any], refs: ReferenceCheck, where: str, sc: dict[str, Any]
) -> list[str]:
    out: list[str] = []
    entry = sc.get("entry")
    if not isinstance(entry, str) or entry not in doc["entries"]:
        return [f"{where}: entry {entry!r} is not an entry of the library"]
    inst = doc["instances"][doc["entries"][entry]]
    owner, owner_kind = inst.get("owner"), inst.get("owner_kind")
    field = sc.get("field")
    if field is not None and not (
        isinstance(field, dict)
        and _num(field.get("width"))
        and _num(field.get("height"))
        and field["width"] > 0
        and field["height"] > 0
        and field.get("edges") in EDGES
    ):
        out.append(f"{where}: field needs a positive width and height and edges in {EDGES}")
    markers = sc.get("markers", {})
    if not isinstance(markers, dict) or not all(
        isinstance(m, dict) and (_point(m.get("at")) or _box(m.get("region")))
        for m in markers.values()
    ):
        out.append(f"{where}: every marker needs 'at' [x, y] or 'region' [x0, y0, x1, y1]")
    obstacles = sc.get("obstacles", [])
    if not isinstance(obstacles, list) or not all(_obstacle(o) for o in obstacles):
        out.append(f"{where}: an obstacle is a circle (center, radius > 0) or a box (region)")
    place = sc.get("place", {})
    if not isinstance(place, dict):
        out.append(f"{where}: place must be an object of group -> placement")
    else:
        for group, p in place.items():
            if not _placement(p):
                out.append(f"{where}: the placement of {group!r} is malformed")
    steps = sc.get("steps")
    if steps is not None and (type(steps) is not int or steps < 1):
        out.append(f"{where}: steps must be a whole number of at least 1")
    for key in ("success", "failure"):
        test = sc.get(key)
        if test is None:
            continue
        if not isinstance(test, dict) or "test" not in test:
            out.append(f"{where}: {key} needs a 'test'")
            continue
        hold = test.get("hold")
        if hold is not None and (type(hold) is not int or hold < 0):
            out.append(f"{where}: the hold of {key} must be a whole number, 0 or more")
        out += _tree(doc, refs, f"{where}, {key}", test["test"], owner, owner_kind)
    return out


def _obstacle(o: Any) -> bool:
    if not isinstance(o, dict):
        return False
    if o.get("kind") == "circle":
        return _point(o.get("center")) and _num(o.get("radius")) and o["radius"] > 0
    return o.get("kind") == "box" and _box(o.get("region"))


def _placement(p: Any) -> bool:
    return (
        isinstance(p, dict)
        and (p.get("count") is None or (type(p["count"]) is int and p["count"] >= 0))
        and (p.get("region") is None or _box(p["region"]))
        and p.get("arrange", "random") in ARRANGEMENTS
        and (p.get("heading") is None or _num(p["heading"]))
    )


def _tree(
    doc: dict[str, Any],
    refs: ReferenceCheck,
    where: str,
    tree: Any,
    owner: Any,
    owner_kind: Any,
) -> list[str]:
    out: list[str] = []
    stack = [tree]
    seen = 0
    while stack:
        node = stack.pop()
        seen += 1
        if seen > MAX_TEST_NODES:
            return [f"{where}: more than {MAX_TEST_NODES} nodes"]
        if not isinstance(node, dict):
            out.append(f"{where}: a test node must be an object")
        elif "op" in node:
            args = node.get("args")
            arity = 1 if node["op"] in UNARY_OPS else 2 if node["op"] in BINARY_OPS else -1
            if arity < 0 or not isinstance(args, list) or len(args) != arity:
                out.append(f"{where}: operator {node['op']!r} with malformed arguments")
            else:
                stack.extend(args)
        elif "feature" in node:
            if owner_kind != "controller":
                out.append(f"{where}: a bare feature needs an entry of a controller")
            else:
                refs.feature(where, node["feature"], owner, "controller")
        else:
            problem = _leaf(node)
            if problem:
                out.append(f"{where}: {problem}")
    return out


def _is_obj(v: Any, *strings: str) -> bool:
    return isinstance(v, dict) and all(isinstance(v.get(k), str) for k in strings)


def _leaf(node: dict[str, Any]) -> str:
    """What is wrong with a leaf of a test tree ('' when nothing)."""
    if "const" in node:
        return "" if _num(node["const"]) else "a constant must be a finite number"
    if "in_state" in node:
        q = node["in_state"]
        ok = _is_obj(q, "group", "state") and q.get("quantifier") in QUANTIFIERS
        return "" if ok else "in_state needs a quantifier, a group and a state"
    if "over" in node:
        o = node["over"]
        ok = _is_obj(o, "group") and o.get("aggregator") in AGGREGATORS
        ok = ok and isinstance(o.get("feature"), dict)
        return "" if ok else "over needs an aggregator, a group and a feature"
    if "distance" in node:
        ok = _is_obj(node["distance"], "group", "marker")
        return "" if ok else "distance needs a group and a marker"
    if "formation" in node:
        f = node["formation"]
        ok = _is_obj(f, "head", "tail", "goal") and _num(f.get("angle"))
        return "" if ok else "formation needs head, tail, goal and an angle"
    return f"unknown test node {sorted(node)[:3]}"
