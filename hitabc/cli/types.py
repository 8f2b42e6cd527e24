"""Click types with the ranges of hitabc/core/limits.py: a value outside its range, NaN
included, is a usage error (exit 2) naming the range, before any work starts."""

from __future__ import annotations

import math
from typing import Any

import click

from hitabc.core.errors import RunError
from hitabc.core.limits import (
    MAX_LEAF_SAMPLES,
    MAX_NEIGHBOURS,
    MAX_REPEATS,
    MAX_SEED,
    MAX_TREE_DEPTH,
    agents_problem,
    max_agents,
    steps_problem,
)


class FiniteFloatRange(click.FloatRange):
    """A FloatRange that refuses NaN (which every comparison lets through) and infinities."""

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        number = super().convert(value, param, ctx)
        if isinstance(number, float) and not math.isfinite(number):
            self.fail(f"{value!r} is not a finite number.", param, ctx)
        return number


class Steps(click.ParamType):
    """A tick count from 1 to the maximum of runs (HITABC_MAX_STEPS, read when used)."""

    name = "integer"

    def convert(self, value: Any, param: click.Parameter | None, ctx: click.Context | None) -> Any:
        steps = click.INT.convert(value, param, ctx)
        if steps < 1:
            self.fail(f"{steps} is not at least 1.", param, ctx)
        problem = steps_problem("", steps)
        if problem:
            self.fail(problem, param, ctx)
        return steps


SEED = click.IntRange(0, MAX_SEED)
TREE_DEPTH = click.IntRange(1, MAX_TREE_DEPTH)
LEAF_SAMPLES = click.IntRange(1, MAX_LEAF_SAMPLES)
NEIGHBOURS = click.IntRange(1, MAX_NEIGHBOURS)
#: Episodes, rounds, seeds, teams, corrections: at least 1.
REPEATS = click.IntRange(1, MAX_REPEATS)
#: The same, where 0 means none.
SOME_REPEATS = click.IntRange(0, MAX_REPEATS)
STEPS = Steps()
SHARE = FiniteFloatRange(0.0, 1.0)
#: Start area per agent, square world units.
AREA = FiniteFloatRange(min=1.0, max=1e9)

# ---- options several commands share -----------------------------------------------------------
#: `run` and `eval`: the start area per agent.
area_option = click.option(
    "--area-per-agent",
    "area",
    type=AREA,
    default=None,
    help="Start area per agent in square world units (default 400: "
    "agents scattered about 20 apart; 16 is a dense start).",
)


def demos_option(help: str) -> Any:  # noqa: A002 - click's own name for it
    """`train` and `score`: the demonstration CSVs (required, repeatable)."""
    return click.option(
        "--demos", "demos", required=True, multiple=True, type=click.Path(), help=help
    )


# ---- callbacks of options whose values are lists or counts -----------------------------------
def positive(ctx: click.Context, param: click.Parameter, value: int) -> int:
    if value is not None and value < 1:
        raise click.BadParameter("must be at least 1")
    return value


def agent_counts(ctx: click.Context, param: click.Parameter, value: str) -> dict[str, int]:
    from hitabc.api.running import parse_counts

    try:
        counts = parse_counts(value)
    except RunError as e:
        raise click.BadParameter(e.diagnostics[0].message) from None
    problem = agents_problem(f"--agents {value}", sum(counts.values()))
    if problem:
        raise click.BadParameter(problem)
    return counts


def formation_names(ctx: click.Context, param: click.Parameter, value: str) -> list[str]:
    from hitabc.api.running import formation_names

    FORMATIONS = formation_names()
    names = [f.strip() for f in value.split(",") if f.strip()]
    unknown = [f for f in names if f not in FORMATIONS] or ([] if names else [value])
    if unknown:
        raise click.BadParameter(
            f"unknown formation '{unknown[0]}'; formations are " + ", ".join(FORMATIONS)
        )
    return names


def int_list(ctx: click.Context, param: click.Parameter, value: str) -> list[int]:
    try:
        out = [int(v) for v in value.split(",") if v.strip()]
    except ValueError:
        raise click.BadParameter(f"'{value}' is not a comma-separated list of numbers") from None
    if not out or any(v < 0 for v in out):
        raise click.BadParameter("give one or more counts, none negative")
    if max(out) > max_agents():
        raise click.BadParameter(agents_problem(f"{param.opts[0]} {max(out)}", max(out)) or "")
    return out


def check_team_size(agents: dict[str, int], teams: int) -> None:
    """A usage error when --teams copies of the --agents are more than the maximum."""
    n = sum(agents.values()) * teams
    problem = agents_problem(f"--teams {teams}", n) if teams > 1 else None
    if problem:
        raise click.UsageError(problem)
