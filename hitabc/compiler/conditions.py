"""Authored transition conditions as JSON expression trees over a behavior's feature list,
and those trees back as spec text."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from hitabc.library.nodes import condition_from_json
from hitabc.library.nodes import condition_text as typed_condition_text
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
def condition_text(expr: Mapping[str, Any], features: Sequence[str]) -> str:
    """An authored condition tree (docs/library-format.md) back as spec text, with only the
    parentheses the precedence needs (hitabc.library.nodes.condition_text, on its JSON)."""
    return typed_condition_text(condition_from_json(expr), features)
