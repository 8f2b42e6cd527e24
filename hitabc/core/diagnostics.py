"""Rendering diagnostics for people (gcc style, with the source line and a caret) and for
tools (JSON)."""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence

from hitabc.core.errors import Diagnostic

#: Diagnostics printed as text before the rest are only counted (HITABC_MAX_DIAGNOSTICS).
DEFAULT_MAX_SHOWN = 100


def _caret_line(source_line: str, col: int, end_col: int, same_line: bool) -> str:
    # Keep tabs from the source so the caret lines up in any terminal.
    prefix = "".join(c if c == "\t" else " " for c in source_line[: max(col - 1, 0)])
    width = max(end_col - col, 1) if same_line and end_col > col else 1
    width = min(width, max(len(source_line) - col + 1, 1))
    return prefix + "^" + "~" * (width - 1)


def render_one(
    d: Diagnostic, sources: Mapping[str, str], split: dict[str, list[str]] | None = None
) -> str:
    """One diagnostic with its source line and caret; `split` caches the lines of each file
    across calls (a file is split once, however many diagnostics it has)."""
    out = [d.headline()]
    text = sources.get(d.span.file)
    if text is not None and d.span.line > 0:
        cache = split if split is not None else {}
        lines = cache.get(d.span.file)
        if lines is None:
            lines = cache[d.span.file] = text.split("\n")
        if d.span.line <= len(lines):
            src = lines[d.span.line - 1]
            gutter = f"{d.span.line:>4} | "
            same = d.span.end_line in (0, d.span.line)
            out.append(gutter + src)
            out.append(
                " " * (len(gutter) - 2) + "| " + _caret_line(src, d.span.col, d.span.end_col, same)
            )
    if d.hint:
        out.append(f"     = hint: {d.hint}")
    return "\n".join(out)


def max_shown() -> int:
    """Most diagnostics printed as text: HITABC_MAX_DIAGNOSTICS, default 100 (0: all)."""
    raw = os.environ.get("HITABC_MAX_DIAGNOSTICS", "").strip()
    return int(raw) if raw.isdigit() else DEFAULT_MAX_SHOWN


def render_text(diags: Sequence[Diagnostic], sources: Mapping[str, str]) -> str:
    """Every diagnostic up to max_shown(), then how many more there are, then the counts.
    (JSON output always holds them all.)"""
    limit = max_shown() or len(diags)
    split: dict[str, list[str]] = {}
    shown = [render_one(d, sources, split) for d in diags[:limit]]
    rest = diags[limit:]
    if rest:
        more_errors = sum(d.is_error for d in rest)
        shown.append(
            f"... and {len(rest)} more ({more_errors} error(s), {len(rest) - more_errors} "
            f"warning(s)) not shown; set HITABC_MAX_DIAGNOSTICS=0 to see them all"
        )
    body = "\n".join(shown)
    errors = sum(d.is_error for d in diags)
    warnings = len(diags) - errors
    summary = f"{errors} error(s), {warnings} warning(s)"
    return f"{body}\n{summary}" if body else summary


def render_json(diags: Sequence[Diagnostic]) -> str:
    import json  # here: text output, the usual one, does without it (start-up)

    errors = sum(d.is_error for d in diags)
    return json.dumps(
        {
            "errors": errors,
            "warnings": len(diags) - errors,
            "diagnostics": [d.to_json() for d in diags],
        },
        indent=2,
    )
