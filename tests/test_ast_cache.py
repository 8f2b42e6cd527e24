"""Parsed files kept between runs (hitabc/syntax/ast_cache.py): a kept tree is the tree a
fresh parse gives, a second run of the command line does not import Lark, and a damaged or
missing entry is parsed again."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from hitabc.core import cache
from hitabc.core.errors import SourceError
from hitabc.syntax import ast_cache, parser

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted((ROOT / "specs").rglob("*.hitab"))


@pytest.fixture
def kept(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Iterator[Path]:
    """Parsed files kept, in a cache folder of the test's own."""
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.delenv("HITABC_NO_CACHE", raising=False)
    monkeypatch.setattr(cache, "KEEP_PARSED_FILES", True)
    yield tmp_path / "hitabc" / "parsed"


def test_a_kept_tree_is_the_parsed_tree(kept: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert len(SHIPPED) > 10
    texts = {str(p): p.read_text("utf-8") for p in SHIPPED}
    fresh = {p: parser._parse(t, p) for p, t in texts.items()}
    first = {p: parser.parse_source(t, p) for p, t in texts.items()}
    assert len(list(kept.iterdir())) == len(texts)

    def no_parsing(text: str, path: str) -> None:
        raise AssertionError(f"{path} parsed again")

    monkeypatch.setattr(parser, "_parse", no_parsing)
    again = {p: parser.parse_source(t, p) for p, t in texts.items()}
    for p in texts:
        assert first[p] == fresh[p] and again[p] == fresh[p], p
        assert again[p] is not first[p]  # each read gives its own (SourceFile is mutable)


def test_the_path_is_part_of_the_entry(kept: Path) -> None:
    text = (ROOT / "specs" / "formations" / "robot.hitab").read_text()
    a, b = parser.parse_source(text, "a.hitab"), parser.parse_source(text, "b.hitab")
    assert a.path == "a.hitab" and b.path == "b.hitab"
    assert a.decls[0].span.file == "a.hitab" and b.decls[0].span.file == "b.hitab"
    assert parser.parse_source(text, "b.hitab") == b


def test_a_damaged_entry_is_parsed_again(kept: Path) -> None:
    text = (ROOT / "specs" / "formations" / "robot.hitab").read_text()
    tree = parser.parse_source(text, "robot.hitab")
    (entry,) = kept.iterdir()
    entry.write_bytes(b"\x80\x05not a pickle")
    assert parser.parse_source(text, "robot.hitab") == tree
    entry.write_bytes(b"")
    assert parser.parse_source(text, "robot.hitab") == tree


def test_a_syntax_error_is_never_kept(kept: Path) -> None:
    for _ in range(2):
        with pytest.raises(SourceError) as e:
            parser.parse_source("hitab 1\nagent {\n", "bad.hitab")
        assert e.value.diagnostics[0].code == "E001"
    assert not kept.exists() or not list(kept.iterdir())


def test_the_folder_is_pruned(kept: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(ast_cache, "MAX_FILES", 5)
    for i in range(7):
        parser.parse_source(f"hitab 1\ntarget T{i} = self\n", f"t{i}.hitab")
    # the sixth made it 6 > 5: down to four fifths (4), then the seventh
    assert len(list(kept.iterdir())) == 5
    assert ast_cache.load("hitab 1\ntarget T6 = self\n", "t6.hitab") is not None


def test_off_outside_the_command_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.KEEP_PARSED_FILES is False
    parser.parse_source("hitab 1\ntarget T = self\n", "t.hitab")
    assert not (tmp_path / "hitabc" / "parsed").exists()


PROGRAM = """
import sys
from hitabc.cli import main
sys.argv[0] = "hitabc"
try:
    main()
finally:
    print("lark imported" if "lark" in sys.modules else "lark not imported", file=sys.stderr)
"""


def test_second_run_of_validate_reads_the_kept_files(tmp_path: Path) -> None:
    """Same output, first run and second; the second imports no Lark."""
    spec = tmp_path / "column.hitab"
    text = (ROOT / "specs" / "formations" / "column.hitab").read_text()
    spec.write_text(
        text.replace('use "line.hitab"', f'use "{ROOT}/specs/formations/line.hitab"').replace(
            "AlignTailNeg(H), Done", "AlignTailNge(H), Done"
        )
    )
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "cache"))
    env.pop("HITABC_NO_CACHE", None)
    runs = [
        subprocess.run(
            [sys.executable, "-c", PROGRAM, "validate", str(spec)],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
        )
        for _ in range(2)
    ]
    first, second = runs
    assert first.returncode == second.returncode == 1
    report, last = first.stderr.strip().rsplit("\n", 1)
    assert "error[E012]: unknown behavior 'AlignTailNge'" in report
    assert (first.stdout, report) == (second.stdout, second.stderr.strip().rsplit("\n", 1)[0])
    assert last == "lark imported"
    assert second.stderr.strip().endswith("lark not imported")
    assert len(list((tmp_path / "cache" / "hitabc" / "parsed").iterdir())) == 4  # and its uses


def test_a_folder_others_can_write_is_not_used(kept: Path) -> None:
    """What the folder holds is loaded as objects: not from a folder anyone else can write."""
    folder = kept.parent
    folder.mkdir(parents=True)
    folder.chmod(0o777)
    assert cache.cache_folder() is None
    tree = parser.parse_source("hitab 1\ntarget T = self\n", "t.hitab")
    assert tree.decls[0].name.text == "T" and not kept.exists()
    folder.chmod(0o700)
    assert cache.cache_folder() == folder
