"""The documented maxima of runs (docs/reliability.md): agents, ticks, and the numeric ranges
of command-line options. A run over a maximum is refused before anything is allocated, with
an estimate of what it would need; each maximum has an environment variable to raise it."""

from __future__ import annotations

import os
import re

from hitabc.core.errors import Diagnostic, Span, UsageError

#: Bytes one agent needs in a run, measured (about 370 bytes for a column formation of
#: 200,000 agents) and rounded up for the trajectory and the controllers above it.
BYTES_PER_AGENT = 1024

DEFAULT_MAX_AGENTS = 1_000_000
DEFAULT_MAX_STEPS = 10_000_000
#: The seeds numpy and scikit-learn take: 0 to 2**32 - 1.
MAX_SEED = 2**32 - 1
#: Deepest split of a learned tree, most samples in a leaf, most neighbours of kNN.
MAX_TREE_DEPTH = 1_000
MAX_LEAF_SAMPLES = 1_000_000_000
MAX_NEIGHBOURS = 1_000_000
#: Most episodes, rounds, corrections or seeds of one command.
MAX_REPEATS = 1_000_000

_SCIENTIFIC = re.compile(r"[0-9]+(\.[0-9]*)?[eE]\+?[0-9]+")


def _from_environment(variable: str, default: int) -> int:
    raw = os.environ.get(variable, "").strip().replace("_", "")
    if not raw:
        return default
    if not raw.isdigit() or int(raw) < 1:
        raise UsageError(
            Diagnostic(
                "E071",
                f"{variable}={raw!r} is not a positive whole number",
                Span("<environment>", 0, 0),
            )
        )
    return int(raw)


def max_agents() -> int:
    """Most agents in one run: HITABC_MAX_AGENTS, default 1,000,000."""
    return _from_environment("HITABC_MAX_AGENTS", DEFAULT_MAX_AGENTS)


def max_steps() -> int:
    """Most ticks of one run or episode: HITABC_MAX_STEPS, default 10,000,000."""
    return _from_environment("HITABC_MAX_STEPS", DEFAULT_MAX_STEPS)


def whole_number(text: str) -> int | None:
    """'12' -> 12, '1e25' -> 10**25 (a count written in scientific notation); None when the
    text is not a whole number."""
    t = text.strip()
    if t.isdigit():
        return int(t)
    if not _SCIENTIFIC.fullmatch(t) or len(t) > 40:
        return None
    from decimal import Decimal, InvalidOperation  # here: rarely needed, slow to import

    try:
        value = Decimal(t)
    except InvalidOperation:
        return None
    if value != value.to_integral_value():
        return None
    # Beyond any maximum either way; an exponent of a billion is not expanded.
    return int(value) if value.adjusted() <= 40 else 10**41


def _amount(n: float) -> str:
    """12,345 or 1.2e+25: digits while they can be read."""
    return f"{n:,.0f}" if n < 1e13 else f"{n:.1e}"


def memory_needed(agents: int) -> str:
    """'about 3 GB' for a run of this many agents."""
    gb = agents * BYTES_PER_AGENT / 1e9
    if gb < 1:
        return f"about {max(1, round(gb * 1000)):,} MB"
    return f"about {_amount(gb)} GB"


def agents_problem(what: str, agents: int) -> str | None:
    """Why a run of `agents` agents is refused, or None when it is within the maximum."""
    limit = max_agents()
    if agents <= limit:
        return None
    return (
        f"{what}: {_amount(agents)} agents is more than the maximum of {limit:,} "
        f"({memory_needed(agents)} needed); set HITABC_MAX_AGENTS to raise it"
    )


def steps_problem(what: str, steps: int) -> str | None:
    """Why a run of `steps` ticks is refused (`what` leads the message), or None."""
    limit = max_steps()
    if steps <= limit:
        return None
    return (
        f"{what}{_amount(steps)} ticks is more than the maximum of {limit:,}; "
        "set HITABC_MAX_STEPS to raise it"
    )
