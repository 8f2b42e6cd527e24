"""The compiled hierarchy read back from a library: which instance a name means, the calls
with their bound targets, the tree of behaviors, joints and members under an instance, and
its rendering as indented text (`hitabc tree`)."""

from __future__ import annotations

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

from hitabc.core.errors import Diagnostic, Span, UsageError
from hitabc.core.names import unknown_behavior

Library = dict[str, Any]

_CALL = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_]*)\s*(?:\((.*)\))?\s*$")


# ---- names and calls -------------------------------------------------------------------
def call_parts(text: str) -> tuple[str, list[tuple[str | None, str]]]:
    """`Name(A, X: B)` -> ("Name", [(None, "A"), ("X", "B")]); the library keeps calls as
    the spec wrote them (see docs/library-format.md)."""
    m = _CALL.match(text)
    if m is None:
        return text, []
    args: list[tuple[str | None, str]] = []
    for part in (m.group(2) or "").split(","):
        if not part.strip():
            continue
        key, sep, value = part.partition(":")
        args.append((key.strip(), value.strip()) if sep else (None, key.strip()))
    return m.group(1), args


def call_name(text: str) -> str:
    return call_parts(text)[0]


def bound_args(text: str, env: dict[str, str]) -> list[str]:
    """The call's arguments with the enclosing behavior's parameters replaced by targets."""
    _, args = call_parts(text)
    return [f"{k}={env.get(v, v)}" if k else env.get(v, v) for k, v in args]


def bound_call(text: str, env: dict[str, str], sep: str = "") -> str:
    """`AlignTailCol(A)` under {A: Goal} -> `AlignTailCol(Goal)` (`sep=" "`: the paper's
    `AlignTailCol (Goal)`)."""
    args = bound_args(text, env)
    return f"{call_name(text)}{sep}({', '.join(args)})" if args else call_name(text)


def instance_label(library: Library, inst: dict[str, Any], sep: str = " ") -> str:
    """`FormCol (Goal)`: the behavior and its bound targets in parameter order."""
    if inst.get("behavior") is None:  # a bare atomic member
        return atomic_label(inst["states"][-1], sep)
    params = library["behaviors"][inst["behavior"]]["params"]
    values = [inst["bindings"].get(q, q) for q in params]
    return f"{inst['behavior']}{sep}({', '.join(values)})" if values else inst["behavior"]


def joint_label(state: dict[str, Any], library: Library, sep: str = "") -> str:
    params = library["joints"][state["joint"]]["params"]
    values = [state["bindings"].get(q, q) for q in params]
    return f"{state['joint']}{sep}({', '.join(values)})" if values else state["joint"]


def atomic_label(state: dict[str, Any], sep: str = "") -> str:
    targets = state.get("targets", [])
    return f"{state['primitive']}{sep}({', '.join(targets)})" if targets else state["primitive"]


# ---- finding instances -----------------------------------------------------------------
def unknown_name(library: Library, name: str, message: str = "") -> UsageError:
    known = [*library["entries"], *library["behaviors"], *(i["name"] for i in library["instances"])]
    return UsageError(
        Diagnostic(
            "E043",
            message or unknown_behavior(name, known),
            Span("<command line>", 0, 0),
            hint="entries: " + ", ".join(sorted(library["entries"])) if library["entries"] else "",
        )
    )


def find_instance(library: Library, name: str) -> int | None:
    """The instance an entry name (`Column`, `FormCol`) or an instance name
    (`FormCol(A=Goal)`) means; None when the name is none of those."""
    if name in library["entries"]:
        return int(library["entries"][name])
    compact = name.replace(" ", "")
    for inst in library["instances"]:
        if inst["name"].replace(" ", "") == compact:
            return int(inst["id"])
    return None


def instance_for(library: Library, name: str) -> int:
    """As find_instance, but a name that means no single instance is a usage error."""
    iid = find_instance(library, name)
    if iid is not None:
        return iid
    many = [i["name"] for i in library["instances"] if i.get("behavior") == name]
    if many:
        raise unknown_name(
            library,
            name,
            f"behavior '{name}' is compiled with several "
            f"bindings: {', '.join(many)}; name one of them",
        )
    raise unknown_name(library, name)


def referenced(library: Library) -> set[int]:
    out: set[int] = set()
    for inst in library["instances"]:
        for s in inst["states"]:
            if s["kind"] == "behavior":
                out.add(s["instance"])
            elif s["kind"] == "joint":
                out.update(m for m in s["members"] if isinstance(m, int))
    return out


def root_instances(library: Library) -> list[int]:
    """Instances nothing else runs: the tops of the hierarchy, by id."""
    used = referenced(library)
    return [i["id"] for i in library["instances"] if i["id"] not in used]


def aliases_to(library: Library, iid: int) -> list[str]:
    """Entry aliases (`Column`) that run this instance."""
    return sorted(
        n for n, i in library["entries"].items() if i == iid and n in library.get("aliases", {})
    )


def written_as(library: Library, written: str | None, inst: dict[str, Any]) -> str:
    """`CreateSpace = MoveAwaySome(X=CM, Y=H)` when the spec called the instance through an
    alias, else the instance's own name."""
    name = call_name(written) if written else None
    if name and name != inst.get("behavior") and name in library.get("aliases", {}):
        return f"{name} = {inst['name']}"
    return inst["name"]


# ---- the tree --------------------------------------------------------------------------
@dataclass
class Node:
    """One line of the hierarchy: what runs (`text`), reached as `role` (a state label or a
    group name); `repeat` marks an instance already expanded higher up."""

    text: str
    role: str = ""
    children: list[Node] = field(default_factory=list)
    repeat: bool = False
    instance: int | None = None  # an instance whose states are still to be listed

    def line(self) -> str:
        text = f"{self.role}: {self.text}" if self.role else self.text
        return f"{text} (see above)" if self.repeat else text


class _TreeBuilder:
    """Builds top-down from a worklist, in the order the lines print, so a hierarchy deeper
    than Python's stack is no problem and 'see above' is true."""

    def __init__(self, library: Library) -> None:
        self.lib = library
        self.expanded: set[int] = set()

    def build(self, iid: int) -> Node:
        root = self.instance(iid)
        stack = [root]
        while stack:
            node = stack.pop()
            if node.instance is not None:
                self.expand(node)
            stack.extend(reversed(node.children))
        return root

    def instance(self, iid: int, role: str = "", written: str | None = None) -> Node:
        inst = self.lib["instances"][iid]
        leaf = inst.get("behavior") is None
        return Node(written_as(self.lib, written, inst), role, instance=None if leaf else iid)

    def expand(self, node: Node) -> None:
        iid, node.instance = node.instance, None
        assert iid is not None
        if iid in self.expanded:
            node.repeat = True
            return
        self.expanded.add(iid)
        node.children = list(self.states(self.lib["instances"][iid]))

    def states(self, inst: dict[str, Any]) -> Iterator[Node]:
        calls = self.lib["behaviors"][inst["behavior"]]["state_calls"]
        for s in inst["states"]:
            if s["kind"] == "start":
                continue
            written = calls.get(s["name"], s["name"])
            role = "" if s["name"] == call_name(written) else s["name"]
            if s["kind"] == "done":
                yield Node("Done", role)
            elif s["kind"] == "atomic":
                yield Node(atomic_label(s), role)
            elif s["kind"] == "behavior":
                yield self.instance(s["instance"], role, written)
            elif s["kind"] == "joint":
                yield self.joint(s, role)

    def joint(self, state: dict[str, Any], role: str) -> Node:
        joint = self.lib["joints"][state["joint"]]
        groups = self.lib["controllers"][joint["controller"]]["groups"]
        members = []
        for g, m, written in zip(groups, state["members"], joint["members"], strict=False):
            if m is None:
                members.append(Node("_", g["name"]))
            elif m == "done":
                members.append(Node("Done", g["name"]))
            else:
                members.append(self.instance(m, g["name"], written))
        return Node(f"joint {joint_label(state, self.lib)}", role, members)


def hierarchy(library: Library, root: str | None = None) -> list[Node]:
    """The tree under one named behavior, or under every root instance."""
    builder = _TreeBuilder(library)
    if root is not None:
        node = builder.build(instance_for(library, root))
        if root in library.get("aliases", {}):
            node.text = f"{root} = {node.text}"
        return [node]
    out = []
    for iid in root_instances(library):
        node = builder.build(iid)
        names = aliases_to(library, iid)
        if names:
            node.text = f"{', '.join(names)} = {node.text}"
        out.append(node)
    return out


def _lines(root: Node) -> Iterator[str]:
    yield root.line()
    # (node, prefix of its line, prefix of its children's lines), without recursion
    stack = [
        (child, "", i == len(root.children) - 1)
        for i, child in reversed(list(enumerate(root.children)))
    ]
    while stack:
        node, prefix, last = stack.pop()
        yield f"{prefix}{'└── ' if last else '├── '}{node.line()}"
        inner = prefix + ("    " if last else "│   ")
        n = len(node.children)
        stack.extend(
            (child, inner, i == n - 1) for i, child in reversed(list(enumerate(node.children)))
        )


def render_tree(library: Library, root: str | None = None) -> str:
    """`hitabc tree`: the hierarchy as an indented text tree with box-drawing characters."""
    blocks = ["\n".join(_lines(node)) for node in hierarchy(library, root)]
    return "\n\n".join(blocks) + "\n"
