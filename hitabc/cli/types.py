"""Click types with the ranges of hitabc/core/limits.py: a value outside its range, NaN
included, is a usage error (exit 2) naming the range, before any work starts."""

from __future__ import annotations

import math
from typing import Any

import click

from hitabc.core.limits import (
    MAX_LEAF_SAMPLES,
    MAX_NEIGHBOURS,
    MAX_REPEATS,
    MAX_SEED,
    MAX_TREE_DEPTH,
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
