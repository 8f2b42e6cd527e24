"""`hitabc fmt`: the canonical layout, idempotent, comments kept, the same compiled library."""

from __future__ import annotations

import random
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hitabc.compiler.pipeline import compile_specs
from hitabc.core.errors import SourceError
from hitabc.editor.fmt import _shape, _tokens, format_text
from hitabc.syntax import parse_source

ROOT = Path(__file__).resolve().parent.parent
SPECS = sorted((ROOT / "specs").rglob("*.hitab"))
ROOTS = ("formations/formations.hitab", "formations/trainer/formations.hitab")

MESSY = """hitab   1
# header comment
use    "robot.hitab"
agent Bot{atomic Forward,Stop   # motion
feature AngleTo( X ) ,DistanceTo(X)
    }
target G=marker "G"
target   Far_Away = closest( group 0 )   # far
   # about Go
behavior Go ( X )for Bot{
  states Forward , Hold=Stop,Done
  features AngleTo(X),DistanceTo( X )


  reads Forward : AngleTo(X)
  transitions{Start->Forward
  Forward->Done when AngleTo(X)>-4and AngleTo(X)< 4 or not(DistanceTo(X)>=.5e1)
       Hold -> Done  when - AngleTo(X) * 2 > 1 - -3
  }}
behavior  GoG=Go(X:G)
"""

EXPECTED = """hitab 1
# header comment
use "robot.hitab"
agent Bot {
    atomic  Forward, Stop  # motion
    feature AngleTo(X), DistanceTo(X)
}
target G        = marker "G"
target Far_Away = closest(group 0)  # far
# about Go
behavior Go(X) for Bot {
    states   Forward, Hold = Stop, Done
    features AngleTo(X), DistanceTo(X)

    reads    Forward: AngleTo(X)
    transitions {
        Start   -> Forward
        Forward -> Done    when AngleTo(X) > -4 and AngleTo(X) < 4 or not (DistanceTo(X) >= .5e1)
        Hold    -> Done    when -AngleTo(X) * 2 > 1 - -3
    }
}
behavior GoG = Go(X: G)
"""


def test_messy_text_gets_the_canonical_layout() -> None:
    assert format_text(MESSY) == EXPECTED
    assert format_text(EXPECTED) == EXPECTED


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.relative_to(ROOT).as_posix())
def test_shipped_specs_are_formatted(path: Path) -> None:
    text = path.read_text("utf-8")
    assert format_text(text, str(path)) == text


def messy(text: str, rng: random.Random) -> str:
    """The same tokens with random whitespace between them (newlines too, except inside a
    line that ends in a comment, which must stay on its line)."""
    out: list[str] = []
    prev = ""
    for tok in _tokens(text):
        if tok.kind == "newline":
            out.append("\n" * rng.choice([1, 1, 1, 2, 3]))
        elif tok.kind == "comment":
            out.append(rng.choice(["", " ", "\t  "]) + tok.text)
        else:
            # Two words need something between them; other tokens may touch.
            gaps = [" ", "  ", "\t", " \n  ", "\n"]
            if not (prev in ("name", "number") and tok.kind in ("name", "number")):
                gaps += ["", "", ""]
            out.append(rng.choice(gaps) + tok.text)
        prev = tok.kind
    return "".join(out)


def _library(root: Path) -> dict[str, Any]:
    libraries = {}
    for spec in ROOTS:
        library = compile_specs([str(root / spec)])[0].to_json()
        library.pop("sources")
        libraries[spec] = library
    return libraries


def test_messy_copy_formats_to_one_layout_and_the_same_library(tmp_path: Path) -> None:
    rng = random.Random(7)
    shutil.copytree(ROOT / "specs", tmp_path / "messy", ignore=shutil.ignore_patterns("*.csv"))
    original = _library(ROOT / "specs")
    for path in sorted((tmp_path / "messy").rglob("*.hitab")):
        text = messy(path.read_text("utf-8"), rng)
        path.write_text(text, "utf-8")
    assert _library(tmp_path / "messy") == original
    run = [sys.executable, "-m", "hitabc", "fmt", str(tmp_path / "messy")]
    assert subprocess.run(run, capture_output=True, cwd=ROOT).returncode == 0
    once = {p: p.read_text() for p in (tmp_path / "messy").rglob("*.hitab")}
    check = subprocess.run(
        [*run[:4], "--check", str(tmp_path / "messy")], capture_output=True, text=True, cwd=ROOT
    )
    assert check.returncode == 0, check.stdout
    assert {p: p.read_text() for p in once} == once
    assert _library(tmp_path / "messy") == original
    # Comments are all still there, in order.
    for p, text in once.items():
        shipped = ROOT / "specs" / p.relative_to(tmp_path / "messy")
        assert [t.text for t in _tokens(text) if t.kind == "comment"] == [
            t.text for t in _tokens(shipped.read_text()) if t.kind == "comment"
        ]


def test_check_lists_files_and_exits_1(tmp_path: Path) -> None:
    good = tmp_path / "good.hitab"
    good.write_text(EXPECTED)
    bad = tmp_path / "bad.hitab"
    bad.write_text(MESSY)
    out = subprocess.run(
        [sys.executable, "-m", "hitabc", "fmt", "--check", str(good), str(bad)],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert (out.returncode, out.stdout) == (1, f"would reformat {bad}\n")
    assert bad.read_text() == MESSY  # --check changes nothing


def test_stdin_to_stdout() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "hitabc", "fmt", "-"],
        input=MESSY,
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert (out.returncode, out.stdout) == (0, EXPECTED)


def test_a_file_that_does_not_parse_is_left_alone(tmp_path: Path) -> None:
    bad = tmp_path / "broken.hitab"
    bad.write_text("hitab 1\nagent X {\n    atomic Forward\n")
    out = subprocess.run(
        [sys.executable, "-m", "hitabc", "fmt", str(bad)], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 1
    assert f"{bad}:4:1: error[E001]: unexpected end of file" in out.stderr
    assert "Traceback" not in out.stderr
    assert bad.read_text() == "hitab 1\nagent X {\n    atomic Forward\n"
    with pytest.raises(SourceError):
        format_text(bad.read_text())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_any_whitespace_between_the_tokens_formats_to_the_same_program(seed: int) -> None:
    shipped = ROOT / "specs" / "formations" / "trainer" / "column.hitab"
    text = messy(shipped.read_text(), random.Random(seed))
    once = format_text(text)
    assert format_text(once) == once
    assert _shape(parse_source(once)) == _shape(parse_source(text))
