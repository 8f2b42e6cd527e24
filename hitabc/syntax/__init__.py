"""Syntax phase: the Lark grammar, the parser and the AST it builds."""

from hitabc.syntax import ast
from hitabc.syntax.parser import decode_source, grammar_text, parse_source

__all__ = ["ast", "decode_source", "grammar_text", "parse_source"]
