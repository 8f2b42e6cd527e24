"""The AST builder of the parser: a Lark transformer inlined into the LALR reductions, which
turns each parse-tree node into an AST dataclass carrying its source span."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from lark import Token, Transformer

from hitabc.core.errors import Span
from hitabc.syntax import ast
from hitabc.syntax.scenario_builder import ScenarioBuilder


def _extent(node: object) -> tuple[int, int, int, int] | None:
    """(line, col, end_line, end_col) of a token, an AST node, or a sequence of them."""
    if isinstance(node, Token):
        return node.line or 0, node.column or 0, node.end_line or 0, node.end_column or 0
    span = node if isinstance(node, Span) else getattr(node, "span", None)
    if isinstance(span, Span):
        return span.line, span.col, span.end_line, span.end_col
    if isinstance(node, (list, tuple)):
        parts = [e for e in map(_extent, node) if e is not None]
        if parts:
            first = min(parts)
            last = max(parts, key=lambda e: (e[2], e[3]))
            return first[0], first[1], last[2], last[3]
    return None


def _tok_span(path: str, tok: Token) -> Span:
    return Span(path, tok.line or 0, tok.column or 0, tok.end_line or 0, tok.end_column or 0)


def _binary_rule(op: str) -> Callable[[_Builder, list[Any]], ast.Binary]:
    """The builder method of one arithmetic rule (`add`, `sub`, ...): a Binary node of `op`."""

    def build(self: _Builder, children: list[Any]) -> ast.Binary:
        left, right = children
        return ast.Binary(op, left, right, self._cover(children))

    return build


#: The scope of a `closest` target: its kind, then the group named and where (group scope only).
_Scope = tuple[str, int | ast.Name | None, Span | None]


class _Owners(list[ast.Name]):
    """The names after `for` or `on`: a list, so it is never taken for a parameter tuple."""


class _Builder(Transformer[Token, Any], ScenarioBuilder):
    """Turns parse-tree nodes into AST dataclasses as the LALR parser reduces them."""

    def __init__(self, path: str) -> None:
        super().__init__()
        self.path = path

    def _cover(self, children: object) -> Span:
        ext = _extent(children)
        return Span(self.path, *ext) if ext else Span(self.path, 0, 0)

    def _name(self, tok: Token) -> ast.Name:
        return ast.Name(str(tok), _tok_span(self.path, tok))

    # -- file structure ---------------------------------------------------------------
    def start(self, children: list[Any]) -> ast.SourceFile:
        header, *items = children
        src = ast.SourceFile(self.path, header[0], header[1])
        for item in items:
            (src.uses if isinstance(item, ast.Use) else src.decls).append(item)
        return src

    def header(self, children: list[Any]) -> tuple[int, Span]:
        (tok,) = children
        return int(tok), _tok_span(self.path, tok)

    def use(self, children: list[Any]) -> ast.Use:
        (tok,) = children
        return ast.Use(str(tok)[1:-1], _tok_span(self.path, tok))

    # -- agents ---------------------------------------------------------------------
    def agent(self, children: list[Any]) -> ast.AgentDecl:
        name, *lines = children
        parent = lines.pop(0) if lines and isinstance(lines[0], ast.Name) else None
        prims = tuple(p for line in lines for p in line)
        return ast.AgentDecl(self._name(name), prims, self._cover(children), parent)

    def extends(self, children: list[Any]) -> ast.Name:
        return self._name(children[0])

    def owners(self, children: list[Any]) -> _Owners:
        return _Owners(self._name(t) for t in children)

    def agent_line(self, children: list[Any]) -> list[ast.PrimDecl]:
        kind, *decls = children
        return [ast.PrimDecl(str(kind), d[0], d[1], d[2]) for d in decls]

    def prim_decl(self, children: list[Any]) -> tuple[ast.Name, tuple[ast.Name, ...], Span]:
        name = self._name(children[0])
        params = children[1] if len(children) > 1 else ()
        return name, params, self._cover(children)

    def param_list(self, children: list[Any]) -> tuple[ast.Name, ...]:
        return tuple(self._name(t) for t in children if t is not None)

    # -- targets --------------------------------------------------------------------
    def target(self, children: list[Any]) -> ast.TargetDecl:
        name, expr = children
        return ast.TargetDecl(self._name(name), expr, self._cover(children))

    def marker_target(self, children: list[Any]) -> ast.TargetExpr:
        return ast.TargetExpr("marker", self._cover(children), marker=str(children[0])[1:-1])

    def self_target(self, children: list[Any]) -> ast.TargetExpr:
        return ast.TargetExpr("self", self._cover(children))

    def associated_target(self, children: list[Any]) -> ast.TargetExpr:
        return ast.TargetExpr("associated", self._cover(children))

    def closest_target(self, children: list[Any]) -> ast.TargetExpr:
        rank_tok, (scope, group, group_span) = children
        rank = 1 if str(rank_tok) == "closest" else 2
        return ast.TargetExpr(
            "closest",
            self._cover(children),
            rank=rank,
            scope=scope,
            group=group,
            group_span=group_span,
        )

    def group_scope(self, children: list[Any]) -> _Scope:
        (ref,) = children
        return "group", ref[0], ref[1]

    def mine_scope(self, children: list[Any]) -> _Scope:
        return "mine", None, None

    def parent_scope(self, children: list[Any]) -> _Scope:
        return "parent", None, None

    def grandparent_scope(self, children: list[Any]) -> _Scope:
        return "grandparent", None, None

    def group_ref(self, children: list[Any]) -> tuple[int | ast.Name, Span]:
        (tok,) = children
        span = _tok_span(self.path, tok)
        return (int(tok), span) if tok.type == "INT" else (self._name(tok), span)

    # -- behaviors ------------------------------------------------------------------
    def behavior(self, children: list[Any]) -> ast.BehaviorDecl:
        name = self._name(children[0])
        rest = list(children[1:])
        params: tuple[ast.Name, ...] = ()
        if rest and isinstance(rest[0], tuple):
            params = rest.pop(0)
        owners = tuple(rest.pop(0))
        states: list[ast.StateDecl] = []
        features: list[ast.Call] = []
        starts: list[ast.Name] = []
        rules: list[ast.Rule] = []
        reads: list[ast.ReadsDecl] = []
        learners: list[ast.LearnerDecl] = []
        has_transitions = False
        for kind, value in rest:
            if kind == "states":
                states.extend(value)
            elif kind == "features":
                features.extend(value)
            elif kind == "reads":
                reads.append(value)
            elif kind == "start":
                starts.append(value)
            elif kind == "learner":
                learners.append(value)
            else:
                has_transitions = True
                rules.extend(value)
        return ast.BehaviorDecl(
            name,
            params,
            owners[0],
            tuple(states),
            tuple(features),
            starts[0] if starts else None,
            tuple(rules),
            self._cover(children),
            has_transitions,
            tuple(reads),
            tuple(learners),
            owners,
        )

    def states_line(self, children: list[Any]) -> tuple[str, list[ast.StateDecl]]:
        return "states", children

    def features_line(self, children: list[Any]) -> tuple[str, list[ast.Call]]:
        return "features", children

    def reads_line(self, children: list[Any]) -> tuple[str, ast.ReadsDecl]:
        names = tuple(self._name(c) for c in children if isinstance(c, Token))
        calls = tuple(c for c in children if isinstance(c, ast.Call))
        return "reads", ast.ReadsDecl(names, calls, self._cover(children))

    def learner_line(self, children: list[Any]) -> tuple[str, ast.LearnerDecl]:
        learner, option, value = children
        decl = ast.LearnerDecl(
            self._name(learner), self._name(option), float(value), self._cover(children)
        )
        return "learner", decl

    def start_line(self, children: list[Any]) -> tuple[str, ast.Name]:
        return "start", self._name(children[0])

    def transitions_block(self, children: list[Any]) -> tuple[str, list[Any]]:
        return "transitions", children

    def state_plain(self, children: list[Any]) -> ast.StateDecl:
        (call,) = children
        return ast.StateDecl(call.name, call, self._cover(children))

    def state_labelled(self, children: list[Any]) -> ast.StateDecl:
        label, call = children
        return ast.StateDecl(self._name(label), call, self._cover(children))

    def rule(self, children: list[Any]) -> ast.Rule:
        source, target, *cond = children
        return ast.Rule(
            self._name(source),
            self._name(target),
            cond[0] if cond else None,
            self._cover(children),
        )

    def transitions_for(self, children: list[Any]) -> ast.TransitionsFor:
        name, *rules = children
        return ast.TransitionsFor(self._name(name), tuple(rules), self._cover(children))

    def alias(self, children: list[Any]) -> ast.AliasDecl:
        name = self._name(children[0])
        params = children[1] if len(children) == 3 else ()
        return ast.AliasDecl(name, params, children[-1], self._cover(children))

    def call(self, children: list[Any]) -> ast.Call:
        name = self._name(children[0])
        if len(children) == 1:
            return ast.Call(name, (), name.span)
        args, close = children[1]
        return ast.Call(name, args, self._cover([children[0], close]), True)

    def call_args(self, children: list[Any]) -> tuple[tuple[ast.Arg, ...], Token]:
        # The rule keeps its parentheses, so a call's span runs from its name to its ')'.
        return tuple(a for a in children if isinstance(a, ast.Arg)), children[-1]

    def pos_arg(self, children: list[Any]) -> ast.Arg:
        return ast.Arg(self._name(children[0]))

    def kw_arg(self, children: list[Any]) -> ast.Arg:
        return ast.Arg(self._name(children[1]), self._name(children[0]))

    # -- controllers ----------------------------------------------------------------
    def controller(self, children: list[Any]) -> ast.ControllerDecl:
        name, *groups = children
        return ast.ControllerDecl(self._name(name), tuple(groups), self._cover(children))

    def group_decl(self, children: list[Any]) -> ast.GroupDecl:
        index, name, type_ = children
        return ast.GroupDecl(int(index), self._name(name), self._name(type_), self._cover(children))

    def joint(self, children: list[Any]) -> ast.JointDecl:
        name = self._name(children[0])
        rest = list(children[1:])
        params: tuple[ast.Name, ...] = ()
        if rest and isinstance(rest[0], tuple):
            params = rest.pop(0)
        controllers = tuple(rest.pop(0))
        requires: tuple[ast.Requirement, ...] = ()
        if rest and isinstance(rest[-1], list):
            requires = tuple(rest.pop())
        return ast.JointDecl(
            name, params, controllers[0], tuple(rest), requires, self._cover(children), controllers
        )

    def member_call(self, children: list[Any]) -> ast.Member:
        return ast.Member(children[0], self._cover(children))

    def member_continue(self, children: list[Any]) -> ast.Member:
        return ast.Member(None, self._cover(children))

    def member_named(self, children: list[Any]) -> ast.Member:
        group, call = children
        return ast.Member(call, self._cover(children), self._name(group))

    def requires(self, children: list[Any]) -> list[ast.Requirement]:
        return list(children)

    def requirement(self, children: list[Any]) -> ast.Requirement:
        group, param, target = (self._name(t) for t in children)
        return ast.Requirement(group, param, target, self._cover(children))

    def group_feature(self, children: list[Any]) -> ast.GroupFeatureDecl:
        name = self._name(children[0])
        rest = list(children[1:])
        params: tuple[ast.Name, ...] = ()
        if rest and isinstance(rest[0], tuple):
            params = rest.pop(0)
        controllers, scope, aggregator, feature = rest
        return ast.GroupFeatureDecl(
            name,
            params,
            controllers[0],
            scope,
            self._name(aggregator),
            feature,
            self._cover(children),
            tuple(controllers),
        )

    def gf_group_index(self, children: list[Any]) -> ast.GroupScope:
        (tok,) = children
        return ast.GroupScope("index", _tok_span(self.path, tok), index=int(tok))

    def gf_group_name(self, children: list[Any]) -> ast.GroupScope:
        (tok,) = children
        return ast.GroupScope("name", _tok_span(self.path, tok), name=str(tok))

    def gf_all(self, children: list[Any]) -> ast.GroupScope:
        return ast.GroupScope("all", self._cover(children))

    # -- conditions -----------------------------------------------------------------
    def _fold(self, op: str, children: list[Any]) -> ast.Expr:
        expr = children[0]
        for right in children[1:]:
            expr = ast.Binary(op, expr, right, self._cover([expr, right]))
        return expr

    def or_(self, children: list[Any]) -> ast.Expr:
        return self._fold("or", children)

    def and_(self, children: list[Any]) -> ast.Expr:
        return self._fold("and", children)

    def not_(self, children: list[Any]) -> ast.Unary:
        return ast.Unary("not", children[0], self._cover(children))

    def neg(self, children: list[Any]) -> ast.Unary:
        return ast.Unary("-", children[0], self._cover(children))

    def compare(self, children: list[Any]) -> ast.Binary:
        left, op, right = children
        return ast.Binary(str(op), left, right, self._cover(children))

    add = _binary_rule("+")
    sub = _binary_rule("-")
    mul = _binary_rule("*")
    div = _binary_rule("/")

    def number(self, children: list[Any]) -> ast.Number:
        return ast.Number(float(children[0]), self._cover(children))

    def true_(self, children: list[Any]) -> ast.Number:
        return ast.Number(1.0, self._cover(children))

    def false_(self, children: list[Any]) -> ast.Number:
        return ast.Number(0.0, self._cover(children))

    def feature_ref(self, children: list[Any]) -> ast.FeatureRef:
        return ast.FeatureRef(children[0], self._cover(children))
