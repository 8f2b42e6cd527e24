"""Graphviz DOT for one HFA of a library or for its whole hierarchy, drawn as in the paper's
Figure 6: joint behaviors and Done as hexagons, sub-behaviors and atomic behaviors as
ellipses, bound targets in parentheses. Output is deterministic: node ids are names, never
instance numbers, and everything is emitted in declaration or sorted order."""

from __future__ import annotations

import re
import shutil
import subprocess
from collections.abc import Callable, Iterator, Mapping, Sequence

from hitabc.core.vocabulary import DONE, START
from hitabc.library.model import Behavior, InstanceState, LibraryData, Slot
from hitabc.library.nodes import condition_text as typed_condition_text
from hitabc.render.tree import (
    aliases_to,
    bound_call,
    call_name,
    find_instance,
    instance_for,
    instance_label,
    joint_label,
    root_instances,
    unknown_name,
    written_for,
)

_GRAPH = (
    'fontname="Helvetica", fontsize=16, labelloc=t, nodesep=0.35, ranksep=0.45, '
    "pad=0.25, bgcolor=white"
)
_NODE = 'fontname="Helvetica", fontsize=13, penwidth=1.4, margin="0.12,0.06"'
_EDGE = 'fontname="Helvetica", fontsize=11, penwidth=1.2, arrowsize=0.8'


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")


def quote(text: str) -> str:
    """A DOT string literal; a newline in `text` becomes a centred line break."""
    return f'"{_escape(text)}"'


def quote_left(lines: Sequence[str]) -> str:
    """A DOT string literal of left-justified lines."""
    return '"' + "".join(f"{_escape(line)}\\l" for line in lines) + '"'


def _attrs(**attrs: str) -> str:
    return ", ".join(f"{k}={quote(v)}" for k, v in attrs.items())


def wrap_condition(text: str, width: int = 32) -> str:
    """A long condition on several lines, broken before `and` / `or`."""
    if len(text) <= width:
        return text
    return re.sub(r" (and|or) ", lambda m: f"\n{m.group(1)} ", text)


# ---- the ways out of a state --------------------------------------------------------------
#: f(slot, bound feature labels, feature types, state) -> [(target state, condition text)]
EdgeRenderer = Callable[[Slot, Sequence[str], Sequence[str], str], list[tuple[str, str]]]


def _authored_edges(slot: Slot, features: Sequence[str]) -> list[tuple[str, str]]:
    """The first rule that holds wins, so rules are numbered when there are several."""
    rules = slot.rules
    out = []
    for i, r in enumerate(rules, 1):
        cond = typed_condition_text(r.when, features) if r.when else "always"
        out.append((r.to, f"{i}. {cond}" if len(rules) > 1 else cond))
    return out


def _constant_edges(
    slot: Slot, features: Sequence[str], feature_types: Sequence[str], state: str
) -> list[tuple[str, str]]:
    return [(str(c), "always") for c in slot.classes[:1]]


def _explained_edges(
    slot: Slot, features: Sequence[str], feature_types: Sequence[str], state: str
) -> list[tuple[str, str]]:
    """Trees and k-NN read as `hitabc explain` reads them (one edge per next state)."""
    from hitabc.learning.explain import transition_edges

    return transition_edges(slot, features, feature_types or None, state)


LEARNER_EDGES: dict[str, EdgeRenderer] = {
    "constant": _constant_edges,
    "tree": _explained_edges,
    "knn": _explained_edges,
}


def register_learner_edges(learner: str, renderer: EdgeRenderer) -> None:
    """The extension point for trained slots: a learner says how its slot reads as edges.
    A learner with no renderer (or a slot its renderer cannot read) is drawn as one edge to
    each state it can choose, labelled with the learner's name."""
    LEARNER_EDGES[learner] = renderer


def slot_edges(
    slot: Slot,
    features: Sequence[str],
    state: str = "",
    feature_types: Sequence[str] = (),
) -> list[tuple[str, str]] | None:
    """(target state, condition text) for each way out of `state`, in priority order; None
    while the state's transitions are still to be learned. A trained slot's edges that stay
    in `state` are not drawn: staying is what a state does when nothing fires."""
    if slot.source == "authored":
        return _authored_edges(slot, features)
    if slot.source != "trained":
        return None
    learner = slot.learner
    renderer = LEARNER_EDGES.get(learner)
    edges = None
    if renderer is not None:
        try:
            edges = renderer(slot, features, feature_types, state)
        except (ImportError, KeyError, IndexError, TypeError, ValueError):
            edges = None  # a slot this renderer cannot read: draw what it can choose
    if edges is None:
        edges = [(c, f"learned ({learner})") for c in slot.classes]
    return [(t, c) for t, c in edges if t != state]


# ---- one HFA ---------------------------------------------------------------------------
def _state_shape(library: LibraryData, label: str, written: str) -> str:
    name = call_name(written)
    if label == START:
        return "circle"
    if label == DONE or name == DONE or name in library.joints:
        return "hexagon"
    return "ellipse"


def _state_label(label: str, written: str, env: Mapping[str, str]) -> str:
    call = bound_call(written, env, sep=" ")
    return call if call_name(written) == label else f"{label}\n{call}"


def _behavior_and_env(library: LibraryData, name: str) -> tuple[str, dict[str, str], str]:
    """(behavior, bindings, title): an instance's bindings, or none for a behavior that is
    drawn as declared (not compiled once, or with several bindings)."""
    iid = find_instance(library, name)
    if iid is not None:
        inst = library.instances[iid]
        if inst.behavior is not None:
            return inst.behavior, dict(inst.bindings), instance_label(library, inst)
    if name in library.behaviors:
        params = library.behaviors[name].params
        return name, {}, f"{name} ({', '.join(params)})" if params else name
    raise unknown_name(library, name)


def render_behavior(library: LibraryData, name: str) -> str:
    """DOT for one HFA: its states and the edges of its transitions."""
    behavior, env, title = _behavior_and_env(library, name)
    decl = library.behaviors[behavior]
    features = [bound_call(f, env) for f in decl.features]
    nodes, edges, untrained = [], [], []
    for label in decl.states:
        slot = decl.transitions.get(label)
        ways = slot_edges(slot, features, label, decl.feature_types) if slot is not None else []
        if ways is None:
            untrained.append(label)
        for target, cond in ways or []:
            edges.append(
                f"  {quote(label)} -> {quote(target)} [{_attrs(label=wrap_condition(cond))}];"
            )
        nodes.append(
            _state_node(library, label, decl.state_calls.get(label, label), env, label in untrained)
        )
    return (
        "\n".join(
            [
                f"digraph {quote(behavior)} {{",
                f"  graph [{_GRAPH}, rankdir=TB, label={quote(title)}];",
                f"  node [{_NODE}];",
                f"  edge [{_EDGE}];",
                *nodes,
                *edges,
                *_untrained_notes(decl.states, untrained, bool(edges)),
                _features_note(features, _reads_lines(decl, env)),
                '  { rank=sink; "features"' + ('; "untrained"' if untrained else "") + " }",
                "}",
            ]
        )
        + "\n"
    )


def _state_node(
    library: LibraryData, label: str, written: str, env: Mapping[str, str], untrained: bool
) -> str:
    shape = _state_shape(library, label, written)
    attrs = {"shape": shape, "label": _state_label(label, written, env)}
    if untrained:
        attrs["style"] = "dashed"
    extra = ", width=0.9, fixedsize=true" if shape == "circle" else ""
    return f"  {quote(label)} [{_attrs(**attrs)}{extra}];"


def _untrained_notes(
    states: Sequence[str], untrained: Sequence[str], has_edges: bool
) -> Iterator[str]:
    """States whose transitions are still to be learned get no edges (they are unknown) but
    dashed outlines, which a note explains. With no edges at all, invisible ones keep the
    states in declaration order."""
    if not untrained:
        return
    if not has_edges:
        for a, b in zip(states, states[1:], strict=False):
            yield f"  {quote(a)} -> {quote(b)} [style=invis];"
    label = quote_left(["dashed: transitions to be", "learned from demonstration"])
    yield f'  "untrained" [shape=note, style=dashed, fontsize=11, label={label}];'


def _features_note(features: Sequence[str], reads: Sequence[str] = ()) -> str:
    lines = ["features:", *(features or ["(none)"])]
    if reads:
        lines += ["reads:", *reads]
    label = quote_left(lines)
    return f'  "features" [shape=note, fontsize=11, label={label}];'


def _reads_lines(decl: Behavior, env: Mapping[str, str]) -> list[str]:
    """'State: features' for each state whose transitions read only some features, the
    states that read the same ones together, in state order."""
    groups: dict[tuple[str, ...], list[str]] = {}
    for state in decl.states:
        names = decl.reads_of(state)
        if names is not None:
            groups.setdefault(tuple(names), []).append(state)
    return [
        f"{', '.join(states)}: {', '.join(bound_call(f, env) for f in names)}"
        for names, states in groups.items()
    ]


# ---- the hierarchy ------------------------------------------------------------------------
class _HierarchyBuilder:
    """Behavior -> sub-behaviors, joint -> member per group, controller -> groups."""

    def __init__(self, library: LibraryData) -> None:
        self.lib = library
        self.nodes: dict[str, str] = {}
        self.edges: dict[str, None] = {}  # ordered and without repeats
        self.controllers: set[str] = set()

    def node(self, key: str, **attrs: str) -> str:
        self.nodes.setdefault(key, f"  {quote(key)} [{_attrs(**attrs)}];")
        return key

    def edge(self, src: str, dst: str, **attrs: str) -> None:
        self.edges[
            f"  {quote(src)} -> {quote(dst)}" + (f" [{_attrs(**attrs)}]" if attrs else "") + ";"
        ] = None

    def instance_key(self, iid: int) -> str:
        inst = self.lib.instances[iid]
        return f"i:{inst.name}" if inst.behavior else f"a:{inst.name}"

    def add(self, iid: int) -> None:
        """The instance and everything under it, from a worklist (no recursion)."""
        stack = [iid]
        while stack:
            stack.extend(reversed(self.instance(stack.pop())))

    def instance(self, iid: int) -> list[int]:
        """Add one instance's node and edges; the instances under it still to be added."""
        inst = self.lib.instances[iid]
        key = self.instance_key(iid)
        if key in self.nodes:
            return []
        self.node(key, shape="ellipse", label=instance_label(self.lib, inst))
        if inst.owner_kind == "controller":
            self.controllers.add(inst.owner)
        if inst.behavior is None:
            return []
        calls = self.lib.behaviors[inst.behavior].state_calls
        below: list[int] = []
        for s in inst.states:
            written = calls.get(s.name, s.name)
            role = {"label": s.name} if s.name != call_name(written) else {}
            if s.kind == "behavior" and s.instance is not None:
                self.edge(key, self.instance_key(s.instance), **role)
                below.append(s.instance)
            elif s.kind == "joint":
                self.edge(key, self.joint_key(s, inst.owner), **role)
                below.extend(self.joint(s, inst.owner))
        return below

    def joint_key(self, state: InstanceState, owner: str) -> str:
        """A joint's node: one per binding, and per controller for a joint several share."""
        joint = self.lib.joints[state.joint or ""]
        shared = joint.controllers is not None
        return f"j:{joint_label(state, self.lib)}" + (f"@{owner}" if shared else "")

    def joint(self, state: InstanceState, owner: str) -> list[int]:
        key = self.joint_key(state, owner)
        if key in self.nodes:
            return []
        self.node(key, shape="hexagon", label=joint_label(state, self.lib, sep=" "))
        joint = self.lib.joints[state.joint or ""]
        groups = self.lib.controllers[owner].groups  # the running controller's own
        below: list[int] = []
        written_as = written_for(joint, groups)
        for g, m, written in zip(groups, state.members or (), written_as, strict=False):
            if m is None:
                continue
            name = call_name(written or "")
            role = f"{g.name}: {name}" if name in self.lib.aliases else g.name
            if m == "done":
                self.edge(key, self.node("done", shape="hexagon", label=DONE), label=role)
            elif isinstance(m, int):
                self.edge(key, self.instance_key(m), label=role)
                below.append(m)
        return below

    def controller(self, name: str) -> None:
        """The controller, its groups, and the controllers that are groups of it."""
        todo = [name]
        while todo:
            name = todo.pop()
            key = f"c:{name}"
            if key in self.nodes:
                continue
            self.node(key, shape="box", style="rounded,bold", label=f"controller {name}")
            for g in self.lib.controllers[name].groups:
                group = self.node(
                    f"g:{name}.{g.index}", shape="box", label=f"group {g.index} {g.name}: {g.type}"
                )
                self.edge(key, group)
                if g.type_kind == "controller":
                    self.edge(group, f"c:{g.type}")
                    todo.append(g.type)


def render_hierarchy(library: LibraryData, root: str | None = None) -> str:
    """DOT for the hierarchy under `root` (an entry or instance name), or under every
    instance nothing else runs."""
    builder = _HierarchyBuilder(library)
    roots = [instance_for(library, root)] if root is not None else root_instances(library)
    for iid in roots:
        builder.add(iid)
    for name in sorted(builder.controllers):
        builder.controller(name)
    for iid in roots:  # the controller a top behavior runs on
        inst = library.instances[iid]
        if inst.owner_kind == "controller":
            builder.edge(f"c:{inst.owner}", builder.instance_key(iid), label="runs", style="dashed")
    title = (
        root
        if root is not None
        else ", ".join(
            ", ".join(aliases_to(library, i)) or library.instances[i].name for i in roots
        )
    )
    out = [
        f"digraph {quote(title)} {{",
        f"  graph [{_GRAPH}, rankdir=LR, label={quote(title)}];",
        f"  node [{_NODE}];",
        f"  edge [{_EDGE}];",
        *builder.nodes.values(),
        *builder.edges,
        "}",
    ]
    return "\n".join(out) + "\n"


# ---- images ---------------------------------------------------------------------------------
class GraphvizError(Exception):
    """Graphviz's `dot` is missing or failed."""


def dot_available() -> bool:
    return shutil.which("dot") is not None


def to_image(dot: str, fmt: str, timeout: float = 60.0) -> bytes:
    """Lay out DOT text with Graphviz and return the image (svg or png) bytes."""
    exe = shutil.which("dot")
    if exe is None:
        raise GraphvizError(
            "Graphviz's 'dot' program was not found on PATH; install Graphviz "
            "(e.g. 'apt-get install graphviz') or render with --format dot"
        )
    try:
        done = subprocess.run(
            [exe, f"-T{fmt}"],
            input=dot.encode("utf-8"),
            capture_output=True,
            timeout=timeout,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired) as e:
        raise GraphvizError(f"running Graphviz failed: {e}") from e
    if done.returncode != 0:
        raise GraphvizError("Graphviz failed: " + done.stderr.decode("utf-8", "replace").strip())
    return done.stdout
