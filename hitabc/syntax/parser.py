"""The .hitab parser: Lark LALR with an inline transformer that builds AST nodes carrying
their source spans, and syntax errors rendered as diagnostics."""

from __future__ import annotations

import functools
import hashlib
import os
from collections.abc import Callable
from importlib import resources
from pathlib import Path
from typing import Any

from lark import Lark, Token, Transformer
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken

from hitabc.core.errors import Diagnostic, SourceError, Span
from hitabc.core.inputs import SPEC as SPEC_CAP
from hitabc.syntax import ast
from hitabc.syntax.scenario_builder import ScenarioBuilder

SUPPORTED_VERSIONS = (1,)
#: The default cap on a spec (HITABC_MAX_SPEC_BYTES raises it: hitabc/core/inputs.py).
MAX_SOURCE_BYTES = SPEC_CAP.default

# Human names for terminals, used in "expected ..." lists.
_TERMINAL_NAMES = {
    "NAME": "a name",
    "INT": "an integer",
    "NUMBER": "a number",
    "STRING": "a quoted string",
    "LBRACE": "'{'",
    "RBRACE": "'}'",
    "LPAR": "'('",
    "RPAR": "')'",
    "COMMA": "','",
    "COLON": "':'",
    "EQUAL": "'='",
    "RANK": "'closest' or 'second_closest'",
    "COMP": "a comparison",
    "$END": "end of file",
}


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
        prims = tuple(p for line in lines for p in line)
        return ast.AgentDecl(self._name(name), prims, self._cover(children))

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
        owner = self._name(rest.pop(0))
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
            owner,
            tuple(states),
            tuple(features),
            starts[0] if starts else None,
            tuple(rules),
            self._cover(children),
            has_transitions,
            tuple(reads),
            tuple(learners),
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
        controller = self._name(rest.pop(0))
        requires: tuple[ast.Requirement, ...] = ()
        if rest and isinstance(rest[-1], list):
            requires = tuple(rest.pop())
        return ast.JointDecl(name, params, controller, tuple(rest), requires, self._cover(children))

    def member_call(self, children: list[Any]) -> ast.Member:
        return ast.Member(children[0], self._cover(children))

    def member_continue(self, children: list[Any]) -> ast.Member:
        return ast.Member(None, self._cover(children))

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
        controller, scope, aggregator, feature = rest
        return ast.GroupFeatureDecl(
            name,
            params,
            self._name(controller),
            scope,
            self._name(aggregator),
            feature,
            self._cover(children),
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


@functools.cache
def grammar_text() -> str:
    return resources.files("hitabc.grammars").joinpath("hitab.lark").read_text("utf-8")


_BUILDER = _Builder("<string>")


def _cache_file() -> str | bool:
    """Where Lark keeps the analysed grammar between runs: the user's cache folder (building
    the LALR tables takes 0.17 s, loading them 0.01 s). The file is named by the grammar's
    digest; Lark rebuilds it when Lark or Python changes. False (no cache) when the folder
    cannot be made or HITABC_NO_CACHE is set."""
    if os.environ.get("HITABC_NO_CACHE"):
        return False
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(base) / "hitabc"
    try:
        folder.mkdir(parents=True, exist_ok=True, mode=0o700)
    except OSError:
        return False
    if not os.access(folder, os.W_OK):
        return False
    digest = hashlib.sha256(grammar_text().encode("utf-8")).hexdigest()[:16]
    return str(folder / f"grammar-{digest}.lark-cache")


@functools.cache
def _parser() -> Lark:
    # One parser per process with the AST builder inlined into the LALR reductions (faster
    # and a quarter of the memory of parse-then-transform); the builder's path is set per file.
    return Lark(
        grammar_text(),
        parser="lalr",
        propagate_positions=True,
        maybe_placeholders=True,
        transformer=_BUILDER,
        cache=_cache_file(),
    )


def decode_source(data: bytes, path: str) -> str:
    """Decode UTF-8 (an optional byte-order mark is dropped); report the first bad byte."""
    limit = SPEC_CAP.limit()
    if len(data) > limit:
        raise SourceError(
            Diagnostic(
                "E004",
                f"file is larger than the limit of {limit} bytes",
                Span(path, 1, 1),
            )
        )
    try:
        # Newlines are normalised here, not in the parser, so the text kept for carets has
        # the same lines as the text parsed (a lone '\r' ends a line too).
        return data.decode("utf-8-sig").replace("\r\n", "\n").replace("\r", "\n")
    except UnicodeDecodeError as e:
        raw = bytes(e.object)  # without the byte-order mark: e.start does not count it
        # Line and column in characters, as the parser counts them.
        before = raw[: e.start].decode("utf-8").replace("\r\n", "\n").replace("\r", "\n")
        line = before.count("\n") + 1
        col = len(before) - (before.rfind("\n") + 1) + 1
        raise SourceError(
            Diagnostic(
                "E003",
                f"file is not UTF-8: byte 0x{raw[e.start]:02x} cannot be decoded",
                Span(path, line, col, line, col + 1),
                hint="save the file as UTF-8",
            )
        ) from e


def parse_source(text: str, path: str = "<string>") -> ast.SourceFile:
    """Parse one file's text into a SourceFile, or raise SourceError with one diagnostic."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    lark = _parser()
    _BUILDER.path = path
    try:
        result = lark.parse(text)
    except UnexpectedInput as e:
        raise SourceError(_syntax_diagnostic(e, text, path)) from None
    assert isinstance(result, ast.SourceFile)  # the builder's `start` makes the root
    if result.version not in SUPPORTED_VERSIONS:
        raise SourceError(
            Diagnostic(
                "E005",
                f"unsupported language version {result.version}",
                result.version_span,
                hint="this hitabc reads version(s) " + ", ".join(map(str, SUPPORTED_VERSIONS)),
            )
        )
    return result


def _expected(e: UnexpectedInput) -> list[str]:
    names = getattr(e, "expected", None) or getattr(e, "allowed", None) or set()
    out = set()
    for n in names:
        if n in _TERMINAL_NAMES:
            out.add(_TERMINAL_NAMES[n])
            continue
        pattern = _parser().get_terminal(n).pattern if n in _terminal_names() else None
        value = getattr(pattern, "value", None)
        out.add(f"'{value}'" if pattern is not None and pattern.type == "str" else n.lower())
    return sorted(out)


@functools.cache
def _terminal_names() -> frozenset[str]:
    return frozenset(t.name for t in _parser().terminals)


def _syntax_diagnostic(e: UnexpectedInput, text: str, path: str) -> Diagnostic:
    expected = _expected(e)
    tail = f"; expected {_join(expected)}" if expected else ""
    if isinstance(e, UnexpectedCharacters):
        pos = e.pos_in_stream or 0
        ch = text[pos] if pos < len(text) else ""
        line, col = e.line, e.column
        return Diagnostic(
            "E002", f"unexpected character {ch!r}{tail}", Span(path, line, col, line, col + 1)
        )
    if isinstance(e, UnexpectedEOF) or (isinstance(e, UnexpectedToken) and e.token.type == "$END"):
        lines = text.split("\n")
        line = len(lines)
        col = len(lines[-1]) + 1
        return Diagnostic(
            "E001", f"unexpected end of file{tail}", Span(path, line, col), hint=_hint_for_eof(text)
        )
    assert isinstance(e, UnexpectedToken)
    tok = e.token
    word = str(tok)
    message = f"unexpected {_describe(tok)}{tail}"
    return Diagnostic("E001", message, _tok_span(path, tok), hint=_hint_for(word, expected))


def _describe(tok: Token) -> str:
    if tok.type == "NAME":
        return f"name '{tok}'"
    return f"'{tok}'"


def _join(items: list[str]) -> str:
    if len(items) <= 1:
        return "".join(items)
    if len(items) > 8:
        return ", ".join(items[:8]) + ", ..."
    return ", ".join(items[:-1]) + " or " + items[-1]


def _hint_for_eof(text: str) -> str:
    if text.count("{") > text.count("}"):
        return "a '{' is never closed"
    if text.count("(") > text.count(")"):
        return "a '(' is never closed"
    return ""


def _hint_for(word: str, expected: list[str]) -> str:
    # Inside another body ('}' expected) or after a behavior's brace closed too early.
    if word in ("states", "features", "start", "transitions") and (
        "'}'" in expected or "'behavior'" in expected
    ):
        return "a 'behavior' body line must be inside the braces of a behavior"
    if word == "=" and "'->'" in expected:
        return "a transition is written 'From -> To when condition'"
    return ""
