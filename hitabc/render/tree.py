"""The compiled hierarchy read back from a library: which instance a name means, the calls
with their bound targets, the tree of behaviors, joints and members under an instance, and
its rendering as indented text (`hitabc tree`)."""

from __future__ import annotations

import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field

from hitabc.core.errors import Diagnostic, Span, UsageError
from hitabc.core.names import unknown_behavior
from hitabc.library.model import Group, Instance, InstanceState, Joint, LibraryData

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


def bound_args(text: str, env: Mapping[str, str]) -> list[str]:
    """The call's arguments with the enclosing behavior's parameters replaced by targets."""
    _, args = call_parts(text)
    return [f"{k}={env.get(v, v)}" if k else env.get(v, v) for k, v in args]


def bound_call(text: str, env: Mapping[str, str], sep: str = "") -> str:
    """`AlignTailCol(A)` under {A: Goal} -> `AlignTailCol(Goal)` (`sep=" "`: the paper's
    `AlignTailCol (Goal)`)."""
    args = bound_args(text, env)
    return f"{call_name(text)}{sep}({', '.join(args)})" if args else call_name(text)


def instance_label(library: LibraryData, inst: Instance, sep: str = " ") -> str:
    """`FormCol (Goal)`: the behavior and its bound targets in parameter order."""
    if inst.behavior is None:  # a bare atomic member
        return atomic_label(inst.states[-1], sep)
    params = library.behaviors[inst.behavior].params
    values = [inst.bindings.get(q, q) for q in params]
    return f"{inst.behavior}{sep}({', '.join(values)})" if values else inst.behavior


def joint_label(state: InstanceState, library: LibraryData, sep: str = "") -> str:
    joint = state.joint or ""
    bindings = state.bindings or {}
    values = [bindings.get(q, q) for q in library.joints[joint].params]
    return f"{joint}{sep}({', '.join(values)})" if values else joint


def atomic_label(state: InstanceState, sep: str = "") -> str:
    targets, primitive = state.targets or (), state.primitive or ""
    return f"{primitive}{sep}({', '.join(targets)})" if targets else primitive


# ---- finding instances -----------------------------------------------------------------
def unknown_name(library: LibraryData, name: str, message: str = "") -> UsageError:
    known = [*library.entries, *library.behaviors, *(i.name for i in library.instances)]
    return UsageError(
        Diagnostic(
            "E043",
            message or unknown_behavior(name, known),
            Span("<command line>", 0, 0),
            hint="entries: " + ", ".join(sorted(library.entries)) if library.entries else "",
        )
    )


def find_instance(library: LibraryData, name: str) -> int | None:
    """The instance an entry name (`Column`, `FormCol`) or an instance name
    (`FormCol(A=Goal)`) means; None when the name is none of those."""
    if name in library.entries:
        return library.entries[name]
    compact = name.replace(" ", "")
    for inst in library.instances:
        if inst.name.replace(" ", "") == compact:
            return inst.id
    return None


def instance_for(library: LibraryData, name: str) -> int:
    """As find_instance, but a name that means no single instance is a usage error."""
    iid = find_instance(library, name)
    if iid is not None:
        return iid
    many = [i.name for i in library.instances if i.behavior == name]
    if many:
        raise unknown_name(
            library,
            name,
            f"behavior '{name}' is compiled with several "
            f"bindings: {', '.join(many)}; name one of them",
        )
    raise unknown_name(library, name)


def referenced(library: LibraryData) -> set[int]:
    """The ids of the instances some state runs (as a child or a joint's member)."""
    out: set[int] = set()
    for inst in library.instances:
        for s in inst.states:
            if s.kind == "behavior" and s.instance is not None:
                out.add(s.instance)
            elif s.kind == "joint":
                out.update(m for m in s.members or () if isinstance(m, int))
    return out


def root_instances(library: LibraryData) -> list[int]:
    """Instances nothing else runs: the tops of the hierarchy, by id."""
    used = referenced(library)
    return [i.id for i in library.instances if i.id not in used]


def aliases_to(library: LibraryData, iid: int) -> list[str]:
    """Entry aliases (`Column`) that run this instance."""
    return sorted(n for n, i in library.entries.items() if i == iid and n in library.aliases)


def written_as(library: LibraryData, written: str | None, inst: Instance) -> str:
    """`CreateSpace = MoveAwaySome(X=CM, Y=H)` when the spec called the instance through an
    alias, else the instance's own name."""
    name = call_name(written) if written else None
    if name and name != inst.behavior and name in library.aliases:
        return f"{name} = {inst.name}"
    return inst.name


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

    def __init__(self, library: LibraryData) -> None:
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
        inst = self.lib.instances[iid]
        leaf = inst.behavior is None
        return Node(written_as(self.lib, written, inst), role, instance=None if leaf else iid)

    def expand(self, node: Node) -> None:
        iid, node.instance = node.instance, None
        assert iid is not None
        if iid in self.expanded:
            node.repeat = True
            return
        self.expanded.add(iid)
        node.children = list(self.states(self.lib.instances[iid]))

    def states(self, inst: Instance) -> Iterator[Node]:
        assert inst.behavior is not None  # a bare atomic member is a leaf, never expanded
        calls = self.lib.behaviors[inst.behavior].state_calls
        for s in inst.states:
            if s.kind == "start":
                continue
            written = calls.get(s.name, s.name)
            role = "" if s.name == call_name(written) else s.name
            if s.kind == "done":
                yield Node("Done", role)
            elif s.kind == "atomic":
                yield Node(atomic_label(s), role)
            elif s.kind == "behavior" and s.instance is not None:
                yield self.instance(s.instance, role, written)
            elif s.kind == "joint":
                yield self.joint(s, role, inst.owner)

    def joint(self, state: InstanceState, role: str, owner: str) -> Node:
        joint = self.lib.joints[state.joint or ""]
        groups = self.lib.controllers[owner].groups  # the running controller's own
        members = []
        written_as = written_for(joint, groups)
        for g, m, written in zip(groups, state.members or (), written_as, strict=False):
            if m is None:
                members.append(Node("_", g.name))
            elif m == "done":
                members.append(Node("Done", g.name))
            elif isinstance(m, int):
                members.append(self.instance(m, g.name, written))
        return Node(f"joint {joint_label(state, self.lib)}", role, members)


def hierarchy(library: LibraryData, root: str | None = None) -> list[Node]:
    """The tree under one named behavior, or under every root instance."""
    builder = _TreeBuilder(library)
    if root is not None:
        node = builder.build(instance_for(library, root))
        if root in library.aliases:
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


def render_tree(library: LibraryData, root: str | None = None) -> str:
    """`hitabc tree`: the hierarchy as an indented text tree with box-drawing characters."""
    blocks = ["\n".join(_lines(node)) for node in hierarchy(library, root)]
    return "\n\n".join(blocks) + "\n"


def written_for(joint: Joint, groups: Sequence[Group]) -> list[str | None]:
    """The member of a joint as written for each of these groups (a controller's, in index
    order): by position, or by group name for named members (None: the group continues)."""
    if joint.member_groups is None:
        return list(joint.members) + [None] * (len(groups) - len(joint.members))
    by_group = dict(zip(joint.member_groups, joint.members, strict=False))
    return [by_group.get(g.name) for g in groups]
