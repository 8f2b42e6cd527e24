"""The .hitab parser: Lark LALR with an inline transformer that builds AST nodes carrying
their source spans, and syntax errors rendered as diagnostics.

Lark and the builder are imported when a file is first parsed: a command whose files are all
in the cache of parsed files (hitabc/syntax/ast_cache.py) never imports them."""

from __future__ import annotations

import functools
import hashlib
from importlib import resources
from typing import TYPE_CHECKING, Any

from hitabc.core import cache
from hitabc.core.errors import Diagnostic, SourceError, Span
from hitabc.core.inputs import SPEC as SPEC_CAP
from hitabc.syntax import ast

if TYPE_CHECKING:
    from lark import Lark, Token
    from lark.exceptions import UnexpectedInput

    from hitabc.syntax.builder import _Builder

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


@functools.cache
def grammar_text() -> str:
    return resources.files("hitabc.grammars").joinpath("hitab.lark").read_text("utf-8")


#: The transformer inlined into the parser (made with it); its path is set per file.
_BUILDER: _Builder | None = None


def __getattr__(name: str) -> Any:
    """`_Builder`, imported on demand (benchmarks/compile_bench.py imports it from here)."""
    if name == "_Builder":
        from hitabc.syntax.builder import _Builder

        return _Builder
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _cache_file() -> str | bool:
    """Where Lark keeps the analysed grammar between runs: the user's cache folder (building
    the LALR tables takes 0.17 s, loading them 0.01 s). The file is named by the grammar's
    digest; Lark rebuilds it when Lark or Python changes. False (no cache) when the folder
    cannot be made or HITABC_NO_CACHE is set."""
    folder = cache.cache_folder()
    if folder is None:
        return False
    digest = hashlib.sha256(grammar_text().encode("utf-8")).hexdigest()[:16]
    return str(folder / f"grammar-{digest}.lark-cache")


@functools.cache
def _parser() -> Lark:
    # One parser per process with the AST builder inlined into the LALR reductions (faster
    # and a quarter of the memory of parse-then-transform); the builder's path is set per file.
    global _BUILDER
    from lark import Lark

    from hitabc.syntax.builder import _Builder

    _BUILDER = _Builder("<string>")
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
    """Parse one file's text into a SourceFile, or raise SourceError with one diagnostic.
    Where parsed files are kept (the command line: hitabc.core.cache.KEEP_PARSED_FILES), a
    text parsed before at this path comes from the cache folder instead."""
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    if not cache.KEEP_PARSED_FILES:
        return _parse(text, path)
    from hitabc.syntax import ast_cache

    kept = ast_cache.load(text, path)
    if kept is None:
        kept = _parse(text, path)
        ast_cache.store(text, path, kept)
    return kept


def _parse(text: str, path: str) -> ast.SourceFile:
    from lark.exceptions import UnexpectedInput

    lark = _parser()
    assert _BUILDER is not None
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
    from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedToken

    from hitabc.syntax.builder import _tok_span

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
