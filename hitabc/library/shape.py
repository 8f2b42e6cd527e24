"""The shape of the learned decision trees of a library: a tree, not a graph. Every node but
the root has exactly one parent and is reached once from the root, the tree is at most
MAX_TREE_DEPTH deep and holds at most MAX_TREE_NODES nodes. A library whose nodes share
children (a graph of 2**63 paths in 64 nodes) would make `explain` and `render` walk every
path; these checks run in one pass over the nodes, without recursion, before any use.

Works on the raw JSON document, after the reference checks have found the arrays well formed
(lists of integers of one length, children after their parents)."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from hitabc.core.limits import MAX_TREE_DEPTH

#: Most nodes of one learned tree (a tree of a million leaves has about two million).
MAX_TREE_NODES = 4_194_304


def tree_shape_problems(doc: dict[str, Any]) -> list[str]:
    """One message per learned tree of `doc` that is not a tree of bounded size."""
    problems: list[str] = []
    for where, slot in _tree_slots(doc):
        problem = tree_shape_problem(slot)
        if problem:
            problems.append(f"{where}: {problem}")
    return problems


def _tree_slots(doc: dict[str, Any]) -> Iterator[tuple[str, dict[str, Any]]]:
    for name, behavior in doc.get("behaviors", {}).items():
        slots = behavior.get("transitions", {}) if isinstance(behavior, dict) else {}
        for state, slot in slots.items() if isinstance(slots, dict) else ():
            where = f"behavior '{name}', state '{state}'"
            while isinstance(slot, dict):
                if slot.get("learner") == "tree" and isinstance(slot.get("children_left"), list):
                    yield where, slot
                slot, where = slot.get("replaces"), f"{where} (the slot training replaced)"


def tree_shape_problem(slot: dict[str, Any]) -> str | None:
    """Why the tree of one trained slot is not a tree of bounded size, or None."""
    left, right = slot["children_left"], slot["children_right"]
    n = len(left)
    if n > MAX_TREE_NODES:
        return f"the tree has {n} nodes; the limit is {MAX_TREE_NODES}"
    parent = [-1] * n
    depth = [0] * n
    for i in range(n):  # parents come before their children: one pass
        for child in (left[i], right[i]):
            if child < 0:
                continue
            if not 0 < child < n:
                return f"tree node {i} has a child {child} outside the tree"
            if parent[child] >= 0:
                return (
                    f"tree node {child} has two parents ({parent[child]} and {i}): "
                    "a tree's nodes share no children"
                )
            if child <= i:
                return f"tree node {i} has a child {child} that comes before it"
            parent[child] = i
            depth[child] = depth[i] + 1
            if depth[child] > MAX_TREE_DEPTH:
                return f"the tree is deeper than {MAX_TREE_DEPTH} levels"
    orphan = next((i for i in range(1, n) if parent[i] < 0), None)
    if orphan is not None:
        return f"tree node {orphan} is not reached from the root"
    return None
