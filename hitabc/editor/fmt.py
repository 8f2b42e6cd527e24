"""`hitabc fmt`: one canonical layout for .hitab files. One statement per line, four spaces per
block, single spaces between tokens, the keyword column of agent and behavior bodies padded,
and the columns of consecutive targets, aliases, joints, group features, controller groups
and transition rules aligned. Comments stay where they are (a comment inside a statement
split over lines moves after it); runs of blank lines become one. The result parses to the
same program as the input (checked on every call), and formatting it again changes nothing.
"""

from __future__ import annotations

import dataclasses
import os
import re
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from hitabc.core.diagnostics import render_text
from hitabc.core.errors import Diagnostic, SourceError, Span
from hitabc.core.fileio import write_text
from hitabc.syntax import decode_source, parse_source
from hitabc.syntax.keywords import TOP_KEYWORDS

INDENT = "    "
#: Width the keyword column of an agent body (`atomic`, `feature`) and of a behavior body
#: (`states`, `features`, `reads`, `start`) is padded to.
AGENT_KW, BEHAVIOR_KW = 7, 8

_TOKEN = re.compile(
    r"""
    (?P<comment>\#[^\n]*)
  | (?P<newline>\n)
  | (?P<ws>[ \t\f\v]+)
  | (?P<string>"[^"\n]*")
  | (?P<arrow>->)
  | (?P<comp><=|>=|==|!=|<|>)
  | (?P<number>[0-9]+\.[0-9]*(?:[eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+
               |\.[0-9]+(?:[eE][+-]?[0-9]+)?|[0-9]+)
  | (?P<name>[A-Za-z][A-Za-z0-9_]*)
  | (?P<punct>[{}(),:=.+\-*/_])
""",
    re.VERBOSE,
)

_TOP = {"hitab", *TOP_KEYWORDS}
_STARTS = {
    "top": _TOP,
    "agent": {"atomic", "feature"},
    "controller": {"group"},
    "behavior": {"states", "features", "reads", "start", "transitions"},
    "scenario": {"entry", "field", "marker", "obstacle", "place", "success", "failure", "steps"},
}
_EXPR_WORDS = {"when", "and", "or", "not"}
#: Words of a scenario line followed by a point `(x, y)`, not a call's arguments.
_POINT_WORDS = {"at", "in", "to", "box"}
_OPERATORS = {"+", "-", "*", "/", "(", ",", "=", ":", "->"}


@dataclass
class _Tok:
    kind: str
    text: str
    line: int


@dataclass
class _Line:
    """One output line: its cells (aligned with the same cells of its neighbours), or a
    comment on its own, or nothing (a blank line)."""

    indent: int
    kind: str = ""  # alignment group; "" for lines aligned with nothing
    cells: list[str] = field(default_factory=list)
    comment: str = ""
    source_line: int = 0  # the source line of the statement's last token

    @property
    def blank(self) -> bool:
        return not self.cells and not self.comment


def _tokens(text: str) -> list[_Tok]:
    out: list[_Tok] = []
    line, pos = 1, 0
    while pos < len(text):
        m = _TOKEN.match(text, pos)
        if m is None:  # the parser accepted the text, so this cannot happen
            raise ValueError(f"line {line}: cannot lex {text[pos]!r}")
        kind = m.lastgroup or ""
        if kind != "ws":
            out.append(_Tok(kind, m.group().rstrip() if kind == "comment" else m.group(), line))
        if kind == "newline":
            line += 1
        pos = m.end()
    return out


def _join(toks: list[_Tok]) -> str:
    """Tokens with the canonical spacing between them."""
    out = ""
    prev: _Tok | None = None
    unary = False
    for t in toks:
        if prev is None or t.text in (",", ")", ":", ".") or prev.text in ("(", ".") or unary:
            space = False
        elif t.text == "(":
            space = not (prev.kind == "name" and prev.text not in _EXPR_WORDS | _POINT_WORDS)
        else:
            space = True
        # A minus after an operator, a comparison or a keyword of conditions is a sign.
        unary = t.text == "-" and (
            prev is None
            or prev.text in _OPERATORS
            or prev.kind == "comp"
            or prev.text in _EXPR_WORDS
        )
        out += (" " if space else "") + t.text
        prev = t
    return out


def _split(toks: list[_Tok], at: str) -> tuple[list[_Tok], list[_Tok]]:
    """Tokens before and from the first `at` outside parentheses."""
    depth = 0
    for i, t in enumerate(toks):
        depth += t.text == "("
        depth -= t.text == ")"
        if depth == 0 and t.text == at:
            return toks[:i], toks[i:]
    return toks, []


def _cells(ctx: str, toks: list[_Tok]) -> tuple[str, list[str]]:
    """The alignment group and cells of one statement."""
    first = toks[0].text
    if ctx == "agent":
        return "", [first.ljust(AGENT_KW) + " " + _join(toks[1:])]
    if ctx in ("behavior", "scenario"):
        return "", [first.ljust(BEHAVIOR_KW) + " " + _join(toks[1:])]
    if ctx == "controller":
        head, rest = _split(toks, ":")
        return "group", [_join(head + rest[:1]), _join(rest[1:])]
    if ctx == "rules":
        source, rest = _split(toks, "->")
        arrow, cond = _split(rest, "when")
        return "rule", [_join(source), _join(arrow), _join(cond)]
    if first == "target":
        head, rest = _split(toks, "=")
        return "target", [_join(head), _join(rest)]
    if first == "behavior":
        head, rest = _split(toks, "=")
        return "alias", [_join(head), _join(rest)]
    if first in ("joint", "group"):
        head, rest = _split(toks, "on")
        return first, [_join(head), _join(rest)]
    return "", [_join(toks)]


class _Formatter:
    def __init__(self, toks: list[_Tok]) -> None:
        self.toks = [t for t in toks if t.kind != "newline"]
        # Newlines before each token: a blank line before it when two or more.
        self.breaks: list[int] = []
        count = 0
        for t in toks:
            if t.kind == "newline":
                count += 1
            else:
                self.breaks.append(count)
                count = 0
        self.lines: list[_Line] = []
        self.ctx: list[str] = ["top"]
        self.cur: list[_Tok] = []
        self.cur_blank = False
        self.pending: list[tuple[_Tok, bool]] = []  # own-line comments met inside a statement
        self._trailing: _Tok | None = None  # a comment after the statement's code

    def blank_line(self) -> None:
        last = self.lines[-1] if self.lines else None
        if (
            last is not None
            and not last.blank
            and not (last.cells and last.cells[-1].endswith("{"))
        ):
            self.lines.append(_Line(0))

    def depth(self) -> int:
        return len(self.ctx) - 1

    def comment_line(self, tok: _Tok, blank: bool) -> None:
        if blank:
            self.blank_line()
        self.lines.append(_Line(self.depth(), comment=tok.text, source_line=tok.line))

    def starts(self, i: int) -> bool:
        t = self.toks[i]
        ctx = self.ctx[-1]
        if ctx == "rules":
            nxt = self.toks[i + 1] if i + 1 < len(self.toks) else None
            return t.kind == "name" and nxt is not None and nxt.text == "->"
        if t.kind != "name" or t.text not in _STARTS[ctx]:
            return False
        if ctx == "top":
            depth = sum((x.text == "(") - (x.text == ")") for x in self.cur)
            return depth == 0
        return True

    def run(self) -> list[_Line]:
        for i, t in enumerate(self.toks):
            blank = self.breaks[i] >= 2
            if t.kind == "comment":
                last = self.cur[-1] if self.cur else None
                if self.breaks[i] == 0 and last is not None:
                    # After code on the same line; a statement split over lines keeps the
                    # last such comment at its end, the others move after it.
                    if self._trailing is not None:
                        self.pending.append((self._trailing, False))
                    self._trailing = t
                elif (
                    self.breaks[i] == 0
                    and self.lines
                    and self.lines[-1].cells
                    and (self.lines[-1].source_line == t.line)
                ):
                    self.lines[-1].comment = t.text  # after a '{' or a '}'
                elif self.cur:
                    self.pending.append((t, blank))
                else:
                    self.comment_line(t, blank and bool(self.lines))
                continue
            if t.text == "{":
                head = self.cur
                self.cur = []
                if self.cur_blank:
                    self.blank_line()
                self.lines.append(_Line(self.depth(), "", [_join(head) + " {"], source_line=t.line))
                self._attach_trailing()
                word = head[0].text
                self.ctx.append(
                    {
                        "agent": "agent",
                        "controller": "controller",
                        "behavior": "behavior",
                        "scenario": "scenario",
                    }.get(word, "rules")
                )
                self._flush_pending()
                continue
            if t.text == "}":
                self._end_statement()
                while self.lines and self.lines[-1].blank:
                    self.lines.pop()
                self.ctx.pop()
                self.lines.append(_Line(self.depth(), "", ["}"], source_line=t.line))
                continue
            if self.cur and self.starts(i):
                self._end_statement()
            if not self.cur:
                self.cur_blank = blank and bool(self.lines)
            self.cur.append(t)
        self._end_statement()
        while self.lines and self.lines[-1].blank:
            self.lines.pop()
        return self.lines

    def _end_statement(self) -> None:
        trailing = self._trailing
        pending = self.pending
        self.pending = []
        if self.cur:
            if self.cur_blank:
                self.blank_line()
            kind, cells = _cells(self.ctx[-1], self.cur)
            self.lines.append(_Line(self.depth(), kind, cells, source_line=self.cur[-1].line))
            self.cur = []
        if trailing is not None:
            self.lines[-1].comment = trailing.text
            self._trailing = None
        for tok, blank in pending:
            self.comment_line(tok, blank)

    def _attach_trailing(self) -> None:
        trailing = self._trailing
        if trailing is not None:
            self.lines[-1].comment = trailing.text
            self._trailing = None

    def _flush_pending(self) -> None:
        for tok, blank in self.pending:
            self.comment_line(tok, blank)
        self.pending = []


def _column_widths(lines: list[_Line]) -> dict[int, list[int]]:
    """The cell widths of each aligned line: runs of lines of one alignment group at one
    indent, broken by blank lines and by code of another kind (comment lines are passed
    over)."""
    widths: dict[int, list[int]] = {}
    run: list[int] = []

    def close() -> None:
        if not run:
            return
        n = max(len(lines[i].cells) for i in run)
        cols = [
            max(len(lines[i].cells[c]) for i in run if c < len(lines[i].cells)) for c in range(n)
        ]
        for i in run:
            widths[i] = cols
        run.clear()

    for i, ln in enumerate(lines):
        if ln.blank:
            close()
        elif ln.cells:
            if run and (
                lines[run[0]].kind != ln.kind or lines[run[0]].indent != ln.indent or not ln.kind
            ):
                close()
            run.append(i)
    close()
    return widths


def _comment_columns(lines: list[_Line], code: list[str]) -> dict[int, int]:
    """Trailing comments of consecutive code lines line up, two spaces after the longest."""
    columns: dict[int, int] = {}
    group: list[int] = []

    def close() -> None:
        if group:
            col = max(len(code[i]) for i in group) + 2
            for i in group:
                columns[i] = col
            group.clear()

    for i, ln in enumerate(lines):
        if ln.cells and ln.comment:
            group.append(i)
        elif ln.cells and ln.kind and group and lines[group[0]].kind == ln.kind:
            continue
        else:
            close()
    close()
    return columns


def _render(lines: list[_Line]) -> str:
    widths = _column_widths(lines)
    out_code: list[str] = []
    for i, ln in enumerate(lines):
        if not ln.cells:
            out_code.append("")
            continue
        cols = widths.get(i)
        if cols and ln.kind:
            parts = [
                c.ljust(cols[k]) if k < len(ln.cells) - 1 else c
                for k, c in enumerate(ln.cells)
                if c or k == 0
            ]
            code = " ".join(parts).rstrip()
        else:
            code = " ".join(c for c in ln.cells if c)
        out_code.append(INDENT * ln.indent + code)
    comment_col = _comment_columns(lines, out_code)
    text: list[str] = []
    for i, ln in enumerate(lines):
        if ln.blank:
            text.append("")
        elif not ln.cells:
            text.append(INDENT * ln.indent + ln.comment)
        elif ln.comment:
            text.append(out_code[i].ljust(comment_col.get(i, len(out_code[i]) + 2)) + ln.comment)
        else:
            text.append(out_code[i])
    return "\n".join(text) + "\n"


def _shape(node: object) -> object:
    """A node with every position left out, for comparing two parses."""
    if isinstance(node, Span):
        return None
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return (
            type(node).__name__,
            *(_shape(getattr(node, f.name)) for f in dataclasses.fields(node) if f.name != "path"),
        )
    if isinstance(node, (list, tuple)):
        return tuple(_shape(x) for x in node)
    return node


def format_text(text: str, path: str = "<string>") -> str:
    """The canonical layout of a .hitab text. Raises SourceError if it does not parse."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    before = parse_source(text, path)
    toks = _tokens(text)
    out = _render(_Formatter(toks).run())
    after = parse_source(out, path)
    comments = [t.text for t in toks if t.kind == "comment"]
    if _shape(after) != _shape(before) or sorted(
        t.text for t in _tokens(out) if t.kind == "comment"
    ) != sorted(comments):
        raise RuntimeError(
            f"{path}: the formatter changed the program or lost a comment; "
            "the file was left as it is"
        )
    return out


def _files(paths: tuple[str, ...]) -> list[str]:
    out: list[str] = []
    for p in paths:
        if p != "-" and os.path.isdir(p):
            out += sorted(str(f) for f in Path(p).rglob("*.hitab"))
        else:
            out.append(p)
    return out


def format_paths(
    paths: tuple[str, ...], check_only: bool, echo: Callable[..., None]
) -> tuple[int, int]:
    """Format files in place (or, with check_only, list those that would change). '-' is
    standard input, written formatted to standard output. Returns (changed, failed); a file
    that cannot be read or parsed is reported as diagnostics and left alone."""
    changed = failed = 0
    for path in _files(paths):
        name = "<stdin>" if path == "-" else path
        text = ""
        try:
            if path == "-":
                data = sys.stdin.buffer.read()
            else:
                try:
                    data = Path(path).read_bytes()
                except OSError as e:
                    raise SourceError(
                        Diagnostic(
                            "E006", f"cannot read '{path}': {e.strerror or e}", Span(path, 0, 0)
                        )
                    ) from e
            text = decode_source(data, name)
            out = format_text(text, name)
        except SourceError as e:
            failed += 1
            echo(render_text(e.diagnostics, {name: text}), err=True)
            continue
        differs = out != text or data != out.encode("utf-8")
        changed += differs
        if path == "-":
            if check_only:
                if differs:
                    echo("would reformat <stdin>", err=True)
            else:
                sys.stdout.write(out)
            continue
        if differs:
            if check_only:
                echo(f"would reformat {path}")
            else:
                write_text(path, out)
                echo(f"reformatted {path}", err=True)
    return changed, failed
