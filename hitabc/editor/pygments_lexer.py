"""A Pygments lexer for .hitab files, registered as the `hitab` lexer (entry point
`pygments.lexers`), so `pygmentize -l hitab`, Sphinx and Markdown renderers colour the code
blocks of the docs. It follows grammars/hitab.lark: anything the language does not have is
an Error token, which the tests look for."""

from __future__ import annotations

from typing import ClassVar

from pygments.lexer import RegexLexer, bygroups, words
from pygments.token import (
    Comment,
    Keyword,
    Name,
    Number,
    Operator,
    Punctuation,
    String,
    Whitespace,
)

_NAME = r"[A-Za-z][A-Za-z0-9_]*"


class HitabLexer(RegexLexer):
    """The .hitab language of hitabc (hierarchical training of agent behaviors)."""

    name = "HiTAB"
    aliases: ClassVar[list[str]] = ["hitab"]
    filenames: ClassVar[list[str]] = ["*.hitab"]
    mimetypes: ClassVar[list[str]] = ["text/x-hitab"]
    url = "https://github.com/hitabc/hitabc"

    tokens: ClassVar[dict[str, list]] = {
        "root": [
            (r"\s+", Whitespace),
            (r"#.*?$", Comment.Single),
            (r'"[^"\n]*"', String.Double),
            # A declaration names what it declares.
            (
                rf"(group)(\s+)(feature)(\s+)({_NAME})",
                bygroups(
                    Keyword.Declaration, Whitespace, Keyword.Declaration, Whitespace, Name.Function
                ),
            ),
            (
                rf"(transitions)(\s+)(for)(\s+)({_NAME})",
                bygroups(Keyword.Declaration, Whitespace, Keyword, Whitespace, Name.Function),
            ),
            (
                rf"(agent|controller)(\s+)({_NAME})",
                bygroups(Keyword.Declaration, Whitespace, Name.Class),
            ),
            (
                rf"(behavior|joint)(\s+)({_NAME})",
                bygroups(Keyword.Declaration, Whitespace, Name.Function),
            ),
            (rf"(target)(\s+)({_NAME})", bygroups(Keyword.Declaration, Whitespace, Name.Constant)),
            (words(("hitab", "use"), suffix=r"\b"), Keyword.Namespace),
            (
                words(
                    (
                        "atomic",
                        "feature",
                        "states",
                        "features",
                        "reads",
                        "start",
                        "transitions",
                        "group",
                    ),
                    suffix=r"\b",
                ),
                Keyword.Declaration,
            ),
            (
                words(
                    (
                        "for",
                        "on",
                        "requires",
                        "when",
                        "marker",
                        "self",
                        "associated",
                        "closest",
                        "second_closest",
                        "my",
                        "parent",
                        "grandparent",
                        "extends",
                        "all",
                    ),
                    suffix=r"\b",
                ),
                Keyword,
            ),
            (words(("and", "or", "not"), suffix=r"\b"), Operator.Word),
            (words(("true", "false"), suffix=r"\b"), Keyword.Constant),
            (words(("Done", "Finished", "Start"), suffix=r"\b"), Name.Builtin),
            (
                words(("Max", "Min", "Average", "Range", "Sum", "Variation"), suffix=r"\b"),
                Name.Builtin,
            ),
            (
                r"[0-9]+\.[0-9]*([eE][+-]?[0-9]+)?|[0-9]+[eE][+-]?[0-9]+|\.[0-9]+([eE][+-]?[0-9]+)?",
                Number.Float,
            ),
            (r"[0-9]+", Number.Integer),
            (_NAME, Name),
            (r"->|<=|>=|==|!=|[<>=+\-*/]", Operator),
            (r"[{}(),:._]", Punctuation),
        ],
    }
