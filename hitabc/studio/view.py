"""What the studio's page draws, from a session: the scene of an episode, the frame of a
tick, the panel of the selected agent or controller, and the HFA as SVG without Graphviz."""

from __future__ import annotations

import colorsys
import functools
import hashlib
import html
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from hitabc.learning.samples import CSV_DIGITS
from hitabc.library.model import LibraryData
from hitabc.studio.engine import AGENT, WATCH

if TYPE_CHECKING:
    from hitabc.studio.session import StudioSession

#: Decimals of positions and headings in a frame.
FRAME_DIGITS = 3


@functools.lru_cache(maxsize=4096)
def _hue(label: str) -> str:
    """A stable colour for a state label."""
    if label in ("-", "Start"):
        return "#9aa0a6"
    h = int(hashlib.sha1(label.encode()).hexdigest()[:6], 16) / 0xFFFFFF
    r, g, b = colorsys.hls_to_rgb(h, 0.55, 0.65)
    return f"#{int(r * 255):02x}{int(g * 255):02x}{int(b * 255):02x}"


def _num(v: float) -> float:
    return round(float(v), FRAME_DIGITS) if math.isfinite(v) else 0.0


def scene(self: StudioSession) -> dict[str, Any]:
    """What does not change during an episode."""
    w = self.engine.world
    types = sorted(set(self.engine.scenario.type_names))
    return {
        "episode": self.episode,
        "seed": self.seed,
        "width": w.params.width,
        "height": w.params.height,
        "radius": w.params.radius,
        "types": types,
        "type": [types.index(t) for t in self.engine.scenario.type_names],
        "group": w.group.tolist(),
        "controller": w.controller.tolist(),
        "ctl_parent": self.engine.ctl_parent.tolist(),
        "ctl_type": list(self.engine.scenario.hierarchy.ctl_type),
        "markers": {k: [_num(x), _num(y)] for k, (x, y) in w.markers.items()},
        "obstacles": [[_num(v) for v in o] for o in w.obstacles.tolist()],
        "boxes": [[_num(v) for v in b] for b in w.boxes.tolist()],
        "scenario": self.scenario_name,
        "behavior": self.behavior,
        "mode": self.mode,
        "buttons": self.states(),
        "behaviors": self.behaviors() if self.mode != WATCH else [],
        "entry": self.entry,
    }


def frame(self: StudioSession) -> dict[str, Any]:
    """The world now: poses, each agent's leaf state (label and colour), the panel."""
    e = self.engine
    w = e.world
    behaviors, states = e.leaf_names()
    labels = [f"{b}/{s}" for b, s in zip(behaviors, states, strict=True)]
    palette: dict[str, str] = {}
    for lab, s in zip(labels, states, strict=True):
        palette.setdefault(lab, _hue(s))
    return {
        "tick": e.tick,
        "episode": self.episode,
        "done": e.top_done(),
        "x": [_num(v) for v in w.pos[:, 0]],
        "y": [_num(v) for v in w.pos[:, 1]],
        "h": [_num(v) for v in w.heading],
        "label": labels,
        "palette": palette,
        "mode": self.mode,
        "samples": len(self.store.samples),
        "trained": self.trained is not None,
        "selected": panel(self),
        "messages": self.messages[-8:],
    }


def panel(self: StudioSession) -> dict[str, Any] | None:
    """The selected agent's or controller's stack: every level's behavior, state and
    feature values (what a press now would record), and its action's targets."""
    if self.selected is None:
        return None
    kind, node = self.selected
    e = self.engine
    is_agent = kind == AGENT
    stacks = e.agents if is_agent else e.ctls
    levels = []
    trained_level = None
    for level in range(int(stacks.depth[node])):
        inst = self.program.instances[int(stacks.inst[node, level])]
        state = inst.states[int(stacks.state[node, level])].name
        X = e.features(stacks, inst, level, np.array([node]), is_agent)[0]
        labels = self.spec.behaviors[inst.behavior].features if inst.behavior else ()
        features = [
            {
                "name": str(labels[j]) if j < len(labels) else f.kind,
                "value": round(float(v), CSV_DIGITS),
            }
            for j, (f, v) in enumerate(zip(inst.features, X, strict=True))
        ]
        levels.append(
            {
                "instance": inst.name,
                "behavior": inst.behavior,
                "state": state,
                "features": features,
            }
        )
        if inst.behavior == self.behavior:
            trained_level = level
    out: dict[str, Any] = {
        "kind": kind,
        "index": node,
        "levels": levels,
        "trained_level": trained_level,
        "done": bool(stacks.done[node, 0]),
    }
    if is_agent:
        out["type"] = e.scenario.type_names[node]
        out["targets"] = targets(self, node)
    else:
        out["type"] = e.scenario.hierarchy.ctl_type[node]
        out["members"] = members(self, node)
    return out


def targets(self: StudioSession, agent: int) -> list[dict[str, Any]]:
    """Where the targets of the agent's current action (and behaviors) are."""
    e = self.engine
    a = e.agents
    names: list[str] = []
    for level in range(int(a.depth[agent])):
        inst = self.program.instances[int(a.inst[agent, level])]
        st = inst.states[int(a.state[agent, level])]
        for t in (*st.targets, *(t for f in inst.features for t in f.targets or ())):
            if t not in names and t in self.program.targets:
                names.append(t)
    out = []
    for t in names:
        r = e.resolve(t, np.array([agent]))
        if bool(r.valid[0]):
            out.append({"name": t, "x": _num(r.pos[0, 0]), "y": _num(r.pos[0, 1])})
    return out


def members(self: StudioSession, ctl: int) -> list[int]:
    """Every agent under controller ctl, its sub-controllers' included."""
    e = self.engine
    under = {ctl}
    changed = True
    while changed:
        changed = False
        for c, p in enumerate(e.ctl_parent.tolist()):
            if p in under and c not in under:
                under.add(c)
                changed = True
    return [i for i, c in enumerate(e.world.controller.tolist()) if c in under]


def ring_svg(library: LibraryData, behavior: str) -> str:
    """A simple SVG of an HFA when Graphviz is missing: the states on a ring, an arrow for
    every transition a slot can take. Each state is a <g class="node"> with a <title>, as
    Graphviz writes them, so the page lights the current one the same way."""
    decl = library.behaviors[behavior]
    states = list(decl.states)
    n = max(len(states), 1)
    size, r = 360, 130
    pos = {
        s: (
            size / 2 + r * math.cos(2 * math.pi * i / n - math.pi / 2),
            size / 2 + r * math.sin(2 * math.pi * i / n - math.pi / 2),
        )
        for i, s in enumerate(states)
    }
    parts = [
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{size}" height="{size}" '
        f'viewBox="0 0 {size} {size}"><defs><marker id="a" viewBox="0 0 10 10" refX="10" '
        'refY="5" markerWidth="6" markerHeight="6" orient="auto"><path d="M0,0L10,5L0,10z"/>'
        "</marker></defs>"
    ]
    for src, slot in decl.transitions.items():
        targets = set(slot.classes) | {r_.to for r_ in slot.rules}
        for dst in sorted(targets - {src}):
            if src in pos and dst in pos:
                (x1, y1), (x2, y2) = pos[src], pos[dst]
                d = math.hypot(x2 - x1, y2 - y1) or 1
                k = 34 / d
                parts.append(
                    f'<line x1="{x1 + (x2 - x1) * k:.1f}" y1="{y1 + (y2 - y1) * k:.1f}"'
                    f' x2="{x2 - (x2 - x1) * k:.1f}" y2="{y2 - (y2 - y1) * k:.1f}" '
                    'stroke="#555" marker-end="url(#a)"/>'
                )
    for s, (x, y) in pos.items():
        t = html.escape(s)
        parts.append(
            f'<g class="node"><title>{t}</title><ellipse cx="{x:.1f}" cy="{y:.1f}" '
            f'rx="34" ry="20" fill="white" stroke="black"/><text x="{x:.1f}" '
            f'y="{y + 4:.1f}" text-anchor="middle" font-size="11">{t}</text></g>'
        )
    parts.append("</svg>")
    return "".join(parts)
