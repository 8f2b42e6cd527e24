"""The syntax phase: AST shapes and spans, line endings, tabs and byte-order marks, comments,
the version header, and which words are keywords."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import GOOD, SPECS, rel_id

from hitabc.core.diagnostics import render_one
from hitabc.core.errors import SourceError
from hitabc.model import load_text, validate
from hitabc.model.check import check
from hitabc.syntax import ast, decode_source, parse_source

SAMPLE = """\
hitab 1
agent Robot { atomic MoveToward(X), Stop feature DistanceTo(X), Obstacle }
target Goal = marker "HomeBase"
behavior GotoAvoid(X) for Robot {
    states   Go = MoveToward(X), Stop, Done
    features DistanceTo(X), Obstacle
    start    Go
    transitions {
        Go -> Done when DistanceTo(X) < 1 or not Obstacle and DistanceTo(X) * 2 >= -3
    }
}
behavior GoHome = GotoAvoid(X: Goal)
"""


def parse(text: str) -> ast.SourceFile:
    return parse_source(text, "t.hitab")


def syntax_error(text: str) -> tuple[str, int, int, str]:
    with pytest.raises(SourceError) as info:
        parse(text)
    (d,) = info.value.diagnostics
    return d.code, d.span.line, d.span.col, d.message


def nodes(node: object) -> Iterator[object]:
    """Every AST node under `node`, itself included."""
    yield node
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        for f in dataclasses.fields(node):
            yield from nodes(getattr(node, f.name))
    elif isinstance(node, (list, tuple)):
        for item in node:
            yield from nodes(item)


def text_at(text: str, span) -> str:
    """The source under a single-line span."""
    assert span.end_line == span.line, span
    return text.split("\n")[span.line - 1][span.col - 1 : span.end_col - 1]


# -- the tree -------------------------------------------------------------------------------


def test_sample_parses_into_declarations() -> None:
    src = parse(SAMPLE)
    assert src.version == 1 and src.uses == []
    agent, target, behavior, alias = src.decls
    assert isinstance(agent, ast.AgentDecl)
    assert [(p.kind, p.name.text, [n.text for n in p.params]) for p in agent.primitives] == [
        ("atomic", "MoveToward", ["X"]),
        ("atomic", "Stop", []),
        ("feature", "DistanceTo", ["X"]),
        ("feature", "Obstacle", []),
    ]
    assert isinstance(target, ast.TargetDecl) and str(target.expr) == 'marker "HomeBase"'
    assert isinstance(behavior, ast.BehaviorDecl)
    assert [s.label.text for s in behavior.states] == ["Go", "Stop", "Done"]
    assert str(behavior.states[0].call) == "MoveToward(X)"
    assert behavior.start is not None and behavior.start.text == "Go"
    assert behavior.has_transitions and len(behavior.rules) == 1
    assert isinstance(alias, ast.AliasDecl) and str(alias.call) == "GotoAvoid(X: Goal)"
    (arg,) = alias.call.args
    assert arg.key is not None and arg.key.text == "X" and arg.value.text == "Goal"


def show(e: ast.Expr) -> str:
    """A condition fully parenthesised, to read precedence off."""
    if isinstance(e, ast.Binary):
        return f"({show(e.left)} {e.op} {show(e.right)})"
    if isinstance(e, ast.Unary):
        return f"({e.op} {show(e.operand)})"
    if isinstance(e, ast.Number):
        return f"{e.value:g}"
    return str(e.call)


@pytest.mark.parametrize(
    "condition, tree",
    [
        ("A or B and C", "(A or (B and C))"),
        ("A and B or C", "((A and B) or C)"),
        ("not A and B", "((not A) and B)"),
        ("not A < 1", "(not (A < 1))"),
        ("A - B - C", "((A - B) - C)"),
        ("A + B * C", "(A + (B * C))"),
        ("-A * B", "((- A) * B)"),
        ("(A + B) / 2", "((A + B) / 2)"),
        ("A(X) >= 1.5e1", "(A(X) >= 15)"),
        ("true or false", "(1 or 0)"),
        ("A != .5 and B == 0", "((A != 0.5) and (B == 0))"),
    ],
)
def test_condition_precedence(condition: str, tree: str) -> None:
    src = parse(f"hitab 1\nbehavior B for R {{ transitions {{ S -> T when {condition} }} }}")
    (behavior,) = src.decls
    assert isinstance(behavior, ast.BehaviorDecl)
    assert show(behavior.rules[0].condition) == tree


# -- spans ----------------------------------------------------------------------------------

SOURCES = [*SPECS, *GOOD]


@pytest.mark.parametrize("path", SOURCES, ids=rel_id)
def test_every_name_span_points_at_its_token(path: Path) -> None:
    text = path.read_text("utf-8")
    for name in (n for n in nodes(parse(text)) if isinstance(n, ast.Name)):
        assert name.span.file == "t.hitab"
        assert text_at(text, name.span) == name.text, name


@pytest.mark.parametrize("path", SOURCES, ids=rel_id)
def test_every_call_span_covers_the_call(path: Path) -> None:
    text = path.read_text("utf-8")
    for call in (n for n in nodes(parse(text)) if isinstance(n, ast.Call)):
        written = text_at(text, call.span)
        assert written.replace(" ", "") == str(call).replace(" ", ""), call


def test_spans_of_sample() -> None:
    src = parse(SAMPLE)
    behavior = src.decls[2]
    assert isinstance(behavior, ast.BehaviorDecl)
    assert (behavior.name.span.line, behavior.name.span.col) == (4, 10)
    rule = behavior.rules[0]
    assert (rule.span.line, rule.span.col) == (9, 9)
    assert text_at(SAMPLE, rule.condition.span) == (
        "DistanceTo(X) < 1 or not Obstacle and DistanceTo(X) * 2 >= -3"
    )
    assert src.version_span.line == 1 and src.version_span.col == 7


def positions(src: ast.SourceFile) -> list[tuple[str, int, int, int]]:
    return [
        (n.text, n.span.line, n.span.col, n.span.end_col)
        for n in nodes(src)
        if isinstance(n, ast.Name)
    ]


def parse_bytes(data: bytes) -> ast.SourceFile:
    return parse(decode_source(data, "t.hitab"))


@pytest.mark.parametrize("newline", [b"\r\n", b"\r"], ids=["CRLF", "CR"])
def test_crlf_and_cr_line_endings_keep_positions(newline: bytes) -> None:
    other = SAMPLE.encode().replace(b"\n", newline)
    assert positions(parse_bytes(other)) == positions(parse(SAMPLE))


def test_crlf_diagnostic_points_at_the_same_place(tmp_path: Path) -> None:
    bad = SAMPLE.replace("GotoAvoid(X: Goal)", "GotoAvod(X: Goal)")
    (tmp_path / "lf.hitab").write_bytes(bad.encode())
    (tmp_path / "crlf.hitab").write_bytes(bad.encode().replace(b"\n", b"\r\n"))
    lf, crlf = (check([str(tmp_path / f"{n}.hitab")]) for n in ("lf", "crlf"))
    found = [(d.code, d.span.line, d.span.col) for d in crlf.diagnostics]
    assert found == [(d.code, d.span.line, d.span.col) for d in lf.diagnostics]
    assert ("E012", 12, 19) in found
    # The source line shown under the diagnostic carries no stray carriage return.
    (unknown,) = (d for d in crlf.diagnostics if d.code == "E012")
    shown = render_one(unknown, crlf.sources)
    assert "\r" not in shown and "GotoAvod(X: Goal)" in shown


def test_utf8_bom_is_dropped_and_keeps_positions() -> None:
    with_bom = b"\xef\xbb\xbf" + SAMPLE.encode()
    assert positions(parse_bytes(with_bom)) == positions(parse(SAMPLE))


def test_bom_does_not_shift_a_bad_byte(tmp_path: Path) -> None:
    path = tmp_path / "t.hitab"
    path.write_bytes(b'\xef\xbb\xbfhitab 1\ntarget A = marker "\xff"\n')
    (d,) = check([str(path)]).diagnostics
    assert (d.code, d.span.line, d.span.col) == ("E003", 2, 20)
    assert "0xff" in d.message


def test_bad_byte_column_counts_characters(tmp_path: Path) -> None:
    path = tmp_path / "t.hitab"
    path.write_bytes('hitab 1\ntarget Café = marker "'.encode() + b'\xe9"\n')
    (d,) = check([str(path)]).diagnostics
    assert (d.code, d.span.line, d.span.col) == ("E003", 2, 23)


def test_tabs_count_as_one_column_and_the_caret_keeps_them() -> None:
    text = "hitab 1\nagent\tRobot {\n\tatomic\tForwrd\n}\n"
    src = parse(text)
    prim = src.decls[0].primitives[0]
    assert (prim.name.span.line, prim.name.span.col) == (3, 9)
    assert text_at(text, prim.name.span) == "Forwrd"
    (d,) = validate(load_text(text, "t.hitab"))
    shown = render_one(d, {"t.hitab": text}).split("\n")
    assert shown[1] == "   3 | \tatomic\tForwrd"
    assert shown[2] == "     | \t      \t^~~~~~"


# -- comments, header, keywords -------------------------------------------------------------


def test_comments_anywhere() -> None:
    text = """# before the header
hitab 1 # after it
# a whole line
agent Robot { # after a brace
    atomic Forward # after a declaration
}
target Hash = marker "not # a comment"  # but this is
"""
    src = parse(text)
    assert [d.name.text for d in src.decls] == ["Robot", "Hash"]
    assert src.decls[1].expr.marker == "not # a comment"


def test_a_file_may_end_without_a_newline_or_with_a_comment() -> None:
    assert parse("hitab 1").decls == []
    assert parse("hitab 1\n# the end").decls == []


@pytest.mark.parametrize(
    "text, expected",
    [
        ("", ("E001", 1, 1)),
        ("agent R {}", ("E001", 1, 1)),
        ("hitab\nagent R {}", ("E001", 2, 1)),
        ("hitab one", ("E001", 1, 7)),
        ("Hitab 1", ("E001", 1, 1)),
        ("agent R {}\nhitab 1", ("E001", 1, 1)),
        ("hitab 1\nhitab 1", ("E001", 2, 1)),
        ("hitab 1.0", ("E001", 1, 8)),
        ("hitab 2", ("E005", 1, 7)),
        ("hitab 0", ("E005", 1, 7)),
        ("# comment first\nhitab 99", ("E005", 2, 7)),
    ],
)
def test_version_header(text: str, expected: tuple[str, int, int]) -> None:
    assert syntax_error(text)[:3] == expected


def test_unsupported_version_says_which_are_read() -> None:
    with pytest.raises(SourceError) as info:
        parse("hitab 2")
    (d,) = info.value.diagnostics
    assert d.message == "unsupported language version 2"
    assert d.hint == "this hitabc reads version(s) 1"


def test_keywords_are_lowercase() -> None:
    assert syntax_error("hitab 1\nAgent Robot { }")[:3] == ("E001", 2, 1)
    assert syntax_error("hitab 1\nagent Robot { Atomic Forward }")[:3] == ("E001", 2, 15)


def test_keywords_where_only_a_name_fits_are_names() -> None:
    # The lexer is contextual: a keyword is a keyword only where the grammar could read one.
    src = parse("hitab 1\ntarget all = self\ntarget states = self\ntarget closest = self")
    assert [d.name.text for d in src.decls] == ["all", "states", "closest"]


def test_keywords_where_a_keyword_fits_are_keywords() -> None:
    # After a state, 'features' starts the next line of the body rather than naming a state.
    src = parse("hitab 1\nbehavior B for R { states A features F }")
    (b,) = src.decls
    assert [s.label.text for s in b.states] == ["A"] and [str(f) for f in b.features] == ["F"]
    # In a group feature, 'all' is the scope, not a group named all.
    src = parse("hitab 1\ngroup feature G on C = (all, Min, Done)")
    assert src.decls[0].scope.kind == "all"


@pytest.mark.parametrize("name", ["X", "Goal2", "Go_Home", "a", "HEAD_0"])
def test_names(name: str) -> None:
    assert parse(f"hitab 1\ntarget {name} = self").decls[0].name.text == name


@pytest.mark.parametrize("text, col", [("_x", 8), ("2x", 8), ("é", 8)])
def test_not_names(text: str, col: int) -> None:
    code, line, c, _ = syntax_error(f"hitab 1\ntarget {text} = self")
    assert (code in ("E001", "E002"), line, c) == (True, 2, col)


# -- syntax errors and their hints ----------------------------------------------------------


def test_syntax_error_names_what_was_expected() -> None:
    code, line, col, message = syntax_error("hitab 1\nbehavior B for { }")
    assert (code, line, col) == ("E001", 2, 16)
    assert message == "unexpected '{'; expected a name"


def test_unexpected_character() -> None:
    code, line, col, message = syntax_error("hitab 1\ntarget G = marker 'x'")
    assert (code, line, col) == ("E002", 2, 19)
    assert message.startswith('unexpected character "\'"')


@pytest.mark.parametrize(
    "text, hint",
    [
        ("hitab 1\nagent R {\n", "a '{' is never closed"),
        ("hitab 1\nbehavior B for R { states X(A, B", "a '{' is never closed"),
        ("hitab 1\njoint J on C = (A(X), B", "a '(' is never closed"),
        (
            "hitab 1\nbehavior B for R { states A }\n features F\n}",
            "a 'behavior' body line must be inside the braces of a behavior",
        ),
        (
            "hitab 1\nbehavior B for R { states A, B transitions { A = B } }",
            "a transition is written 'From -> To when condition'",
        ),
    ],
)
def test_syntax_hints(text: str, hint: str) -> None:
    with pytest.raises(SourceError) as info:
        parse(text)
    assert info.value.diagnostics[0].hint == hint


def test_end_of_file_points_past_the_last_line() -> None:
    code, line, col, message = syntax_error("hitab 1\nagent R { atomic Forward")
    assert (code, line, col) == ("E001", 2, 25)
    assert message.startswith("unexpected end of file; expected")
