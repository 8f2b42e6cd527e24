"""Authored transition conditions as JSON expression trees over a behavior's feature list."""

from __future__ import annotations

from typing import Any

from ..syntax import ast


def condition_to_json(expr: ast.Expr, features: list[str]) -> dict[str, Any]:
    """{"const": v} | {"feature": i} | {"op": o, "args": [...]}; `i` indexes `features`."""
    if isinstance(expr, ast.Number):
        return {"const": expr.value}
    if isinstance(expr, ast.FeatureRef):
        return {"feature": features.index(str(expr.call))}
    if isinstance(expr, ast.Unary):
        return {"op": "not" if expr.op == "not" else "neg",
                "args": [condition_to_json(expr.operand, features)]}
    return {"op": expr.op, "args": [condition_to_json(expr.left, features),
                                    condition_to_json(expr.right, features)]}
