"""Highlighting: the Pygments lexer `hitab` (an entry point) and the VS Code extension's
TextMate grammar, over the shipped specs and the docs' code blocks."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from pygments.lexers import get_lexer_by_name, get_lexer_for_filename
from pygments.token import Comment, Error, Keyword, Name, Number

from hitabc.core.errors import SourceError
from hitabc.syntax import parse_source

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").rglob("*.hitab"))
VSCODE = ROOT / "editors" / "vscode"


def doc_blocks() -> list[tuple[str, str]]:
    out = []
    for md in sorted((ROOT / "docs").glob("*.md")):
        for i, m in enumerate(re.finditer(r"```hitab\n(.*?)```", md.read_text(), re.S)):
            out.append((f"{md.name}#{i}", m.group(1)))
    return out


def test_lexer_is_registered() -> None:
    assert type(get_lexer_by_name("hitab")).__name__ == "HitabLexer"
    assert get_lexer_for_filename("column.hitab").name == "HiTAB"


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_error_token_on_shipped_specs(path: Path) -> None:
    tokens = list(get_lexer_by_name("hitab").get_tokens(path.read_text()))
    assert [v for t, v in tokens if t is Error] == []


BLOCKS = doc_blocks()


@pytest.mark.parametrize("block", BLOCKS, ids=[b[0] for b in BLOCKS])
def test_doc_blocks_have_an_error_token_only_where_the_parser_finds_a_bad_character(
    block: tuple[str, str],
) -> None:
    """The docs' examples are the lexer's test cases. One shows an unexpected character on
    purpose (E002): there, and only there, the lexer marks an Error."""
    text = block[1]
    errors = [v for t, v in get_lexer_by_name("hitab").get_tokens(text) if t is Error]
    try:
        parse_source(text)
        codes = []
    except SourceError as e:
        codes = [d.code for d in e.diagnostics]
    assert bool(errors) == ("E002" in codes), (errors, codes)


def test_token_kinds() -> None:
    text = "hitab 1\nbehavior Go(X) for Bot {  # go\n    states   Forward, Done\n}\n"
    tokens = [(t, v) for t, v in get_lexer_by_name("hitab").get_tokens(text) if v.strip()]
    assert (Keyword.Namespace, "hitab") in tokens and (Number.Integer, "1") in tokens
    assert (Keyword.Declaration, "behavior") in tokens and (Name.Function, "Go") in tokens
    assert (Comment.Single, "# go") in tokens and (Name.Builtin, "Done") in tokens
    assert (Keyword.Declaration, "states") in tokens and (Name, "Forward") in tokens


def test_vscode_extension_declares_the_language() -> None:
    package = json.loads((VSCODE / "package.json").read_text())
    (lang,) = package["contributes"]["languages"]
    assert lang["id"] == "hitab" and lang["extensions"] == [".hitab"]
    (grammar,) = package["contributes"]["grammars"]
    assert grammar["language"] == "hitab" and grammar["scopeName"] == "source.hitab"
    assert (VSCODE / grammar["path"]).is_file()
    config = json.loads((VSCODE / "language-configuration.json").read_text())
    assert config["comments"]["lineComment"] == "#"
    assert ["{", "}"] in config["brackets"] and ["(", ")"] in config["brackets"]


TMGRAMMAR_TEST = VSCODE / "node_modules" / ".bin" / "vscode-tmgrammar-test"


@pytest.mark.skipif(
    not TMGRAMMAR_TEST.exists() or shutil.which("node") is None,
    reason="npm install in editors/vscode first (docs/editors.md)",
)
def test_textmate_grammar() -> None:
    """The grammar tests of editors/vscode/tests (written over the shipped specs) pass."""
    out = subprocess.run(
        [str(TMGRAMMAR_TEST), "-g", "syntaxes/hitab.tmLanguage.json", "tests/*.test.hitab"],
        cwd=VSCODE,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.skipif(
    not TMGRAMMAR_TEST.exists() or shutil.which("node") is None,
    reason="npm install in editors/vscode first (docs/editors.md)",
)
def test_textmate_grammar_marks_nothing_invalid_in_shipped_specs(tmp_path: Path) -> None:
    """Every shipped spec, tokenised by the grammar (vscode-tmgrammar-snap): no character
    falls through to invalid.illegal, which a character outside the language does."""
    for spec in SPECS:
        name = spec.relative_to(ROOT / "specs").as_posix().replace("/", "__")
        shutil.copy(spec, tmp_path / name)
    (tmp_path / "bad.hitab").write_text("hitab 1\ntarget Home = marker 'HomeBase'\n")
    snap = VSCODE / "node_modules" / ".bin" / "vscode-tmgrammar-snap"
    out = subprocess.run(
        [str(snap), "-g", "syntaxes/hitab.tmLanguage.json", "-u", f"{tmp_path}/*.hitab"],
        cwd=VSCODE,
        capture_output=True,
        text=True,
    )
    assert out.returncode == 0, out.stdout + out.stderr
    snaps = {p.name: p.read_text() for p in tmp_path.glob("*.snap")}
    assert len(snaps) == len(SPECS) + 1
    assert [n for n, text in snaps.items() if "invalid.illegal" in text] == ["bad.hitab.snap"]
