"""Render phase: a compiled or trained library as Graphviz DOT (one HFA, or the hierarchy)
and as an indented text tree."""

from hitabc.compiler.conditions import condition_text
from hitabc.render.dot import (
    LEARNER_EDGES,
    GraphvizError,
    dot_available,
    register_learner_edges,
    render_behavior,
    render_hierarchy,
    slot_edges,
    to_image,
)
from hitabc.render.tree import hierarchy, render_tree

__all__ = [
    "LEARNER_EDGES",
    "GraphvizError",
    "condition_text",
    "dot_available",
    "hierarchy",
    "register_learner_edges",
    "render_behavior",
    "render_hierarchy",
    "render_tree",
    "slot_edges",
    "to_image",
]
