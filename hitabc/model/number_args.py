"""Numeric arguments of primitive calls (`Near(Home, 2.5)`): which parameters of a primitive
take numbers, and what is wrong with an argument given for one (docs/primitives.md,
Numeric parameters)."""

from __future__ import annotations

from collections.abc import Mapping

from hitabc.core.catalog import Catalog, NumberParam
from hitabc.core.errors import Diagnostic
from hitabc.syntax import ast


def numeric_params(
    catalog: Catalog, name: str, declared: tuple[str, ...]
) -> dict[str, NumberParam]:
    """The numeric parameters of primitive `name` under the names its agent type declared
    (a primitive's targets come first, then its numbers)."""
    spec = catalog.get(name)
    if spec is None or not spec.numbers:
        return {}
    return dict(zip(declared[spec.arity :], spec.numbers, strict=False))


def argument_problem(
    arg: ast.Arg, param: str, numbers: Mapping[str, NumberParam], what: str
) -> Diagnostic | None:
    """A number where a target is wanted, a target where a number is, or a number out of its
    range; None when `arg` fits (a target's name is checked by the caller)."""
    wanted = numbers.get(param)
    if wanted is None:
        if arg.number is None:
            return None
        return Diagnostic(
            "E041",
            f"'{arg.value}' is a number; parameter '{param}' of {what} takes a target",
            arg.value.span,
            hint="only a primitive's numeric parameters take numbers (docs/primitives.md)",
        )
    if arg.number is None:
        return Diagnostic(
            "E041",
            f"parameter '{param}' of {what} takes a number, not '{arg.value}'",
            arg.value.span,
            hint=f"write a number literal: {wanted.describe()}; numbers are not passed "
            "through behavior parameters",
        )
    why = wanted.out_of_range(arg.number)
    if why:
        return Diagnostic(
            "E047",
            f"parameter '{param}' of {what} must be {why}, not {arg.value}",
            arg.value.span,
            hint=wanted.describe(),
        )
    return None
