"""Suggestions for misspelt names, shared by every phase that reports an unknown name."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


def did_you_mean(name: str, candidates: Iterable[str]) -> str:
    """` (did you mean 'X'?)` for the closest candidate, or '' when none is close."""
    close = difflib.get_close_matches(name, sorted(set(candidates)), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def unknown_behavior(name: str, known: Iterable[str], kind: str = "behavior") -> str:
    """The one wording of every command for a behavior it does not know:
    `unknown behavior 'FormCl' (did you mean 'FormCol'?); behaviors are: ...`."""
    names = sorted(set(known))
    shown = ", ".join(names[:12]) + (f", ... ({len(names) - 12} more)" if len(names) > 12 else "")
    plural = "entries" if kind == "entry" else f"{kind}s"
    listed = f"; {plural} are: {shown}" if names else f"; there are no {plural}"
    return f"unknown {kind} '{name}'{did_you_mean(name, names)}{listed}"
