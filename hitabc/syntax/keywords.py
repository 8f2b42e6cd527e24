"""Keywords of the `.hitab` language that the editor tools need by name (grammars/hitab.lark
is where they are defined): the words that begin a top-level declaration."""

from __future__ import annotations

#: Words that begin a declaration at the top level of a file (after the `hitab 1` header).
TOP_KEYWORDS = (
    "use",
    "agent",
    "target",
    "behavior",
    "controller",
    "joint",
    "group",
    "transitions",
    "scenario",
)
