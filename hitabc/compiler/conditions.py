"""Authored transition conditions as JSON expression trees over a behavior's feature list,
and those trees back as spec text."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hitabc.syntax import ast


def condition_to_json(expr: ast.Expr, features: list[str]) -> dict[str, Any]:
    """{"const": v} | {"feature": i} | {"op": o, "args": [...]}; `i` indexes `features`."""
    if isinstance(expr, ast.Number):
        return {"const": expr.value}
    if isinstance(expr, ast.FeatureRef):
        return {"feature": features.index(str(expr.call))}
    if isinstance(expr, ast.Unary):
        return {
            "op": "not" if expr.op == "not" else "neg",
            "args": [condition_to_json(expr.operand, features)],
        }
    assert isinstance(expr, ast.Binary), "scenario tests are compiled by compiler.scenarios"
    return {
        "op": expr.op,
        "args": [condition_to_json(expr.left, features), condition_to_json(expr.right, features)],
    }


# -- and back to text ------------------------------------------------------------------
_PRECEDENCE = {
    "or": 1,
    "and": 2,
    "not": 3,
    "<": 4,
    "<=": 4,
    ">": 4,
    ">=": 4,
    "==": 4,
    "!=": 4,
    "+": 5,
    "-": 5,
    "*": 6,
    "/": 6,
    "neg": 7,
}


def _number(value: Any) -> str:
    f = float(value)
    return str(int(f)) if f.is_integer() and abs(f) < 1e15 else repr(f)


def condition_text(expr: Mapping[str, Any], features: Sequence[str]) -> str:
    """An authored condition tree (docs/library-format.md) back as spec text, with only the
    parentheses the precedence needs."""
    if "const" in expr:
        return _number(expr["const"])
    if "feature" in expr:
        return features[expr["feature"]]
    op, args = expr["op"], expr["args"]
    prec = _PRECEDENCE[op]
    if op in ("not", "neg"):
        inner = _operand(args[0], features, prec, tight=False)
        return f"not {inner}" if op == "not" else f"-{inner}"
    # Chains are left-nested as the parser builds them; comparisons do not chain at all.
    left = _operand(args[0], features, prec, tight=prec == 4)
    right = _operand(args[1], features, prec, tight=True)
    return f"{left} {op} {right}"


def _operand(expr: Mapping[str, Any], features: Sequence[str], parent: int, tight: bool) -> str:
    text = condition_text(expr, features)
    prec = _PRECEDENCE.get(expr.get("op", ""), 8)
    return f"({text})" if prec < parent or (tight and prec == parent) else text
