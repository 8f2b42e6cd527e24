"""Property tests of the front end: whatever the bytes of a spec, `check` either validates it or
reports our diagnostics (a code from hitabc.core.codes, a real line), and never raises anything but
a HitabError. Inputs are the shipped specs and the good corpus, cut, mutated and shuffled, plus
random bytes and soups of the grammar's own tokens.

HITABC_FUZZ_EXAMPLES sets the examples per property (default 60, quick enough for every run)."""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

import pytest
from conftest import CORPUS, GOOD, ROOT, SPECS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hitabc.core.codes import CODES
from hitabc.core.diagnostics import render_json, render_text
from hitabc.core.errors import NO_SPAN, Diagnostic, HitabError
from hitabc.model.check import check
from hitabc.syntax import grammar_text

EXAMPLES = int(os.environ.get("HITABC_FUZZ_EXAMPLES", "60"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: (folder, text) of every seed; a mutant is checked in its seed's folder, so its includes load.
Seed = tuple[str, str]
SEEDS: list[Seed] = [
    (p.parent.relative_to(ROOT).as_posix(), p.read_text("utf-8")) for p in [*SPECS, *GOOD]
]
TEXTS: list[str] = [text for _, text in SEEDS]
FORMATIONS = "specs/formations"


@pytest.fixture(scope="module")
def workdir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A copy of specs/ and of the good corpus, laid out as in the repository."""
    root = tmp_path_factory.mktemp("fuzz")
    for tree in (ROOT / "specs", CORPUS / "good"):
        shutil.copytree(tree, root / tree.relative_to(ROOT))
    return root


def only_our_diagnostics(workdir: Path, data: bytes, folder: str = FORMATIONS) -> None:
    """Check `data` as a file in `folder` of the work folder; every outcome must be ours."""
    path = workdir / folder / "fuzzed.hitab"
    path.write_bytes(data)
    try:
        result = check([str(path)])
    except HitabError as e:  # allowed, though check() itself reports rather than raises
        diags, sources = e.diagnostics, {}
    else:
        diags, sources = result.diagnostics, result.sources
    for d in diags:
        assert_ours(d)
    render_text(diags, sources)
    render_json(diags)


def assert_ours(d: Diagnostic) -> None:
    assert d.code in CODES, d.headline()
    assert d.message, d.headline()
    if d.span != NO_SPAN:
        assert d.span.line >= 1 and d.span.col >= 1, d.headline()


# -- mutations of real specs -----------------------------------------------------------------

seeds = st.sampled_from(SEEDS)
GRAMMAR_CHARS = '{}()[],:=-><!+*/#._"\n\t \\0123456789aAzZ_é\u00a0\ufeff\r'


@st.composite
def truncations(draw: st.DrawFn) -> Seed:
    folder, text = draw(seeds)
    return folder, text[: draw(st.integers(0, len(text)))]


@st.composite
def single_edits(draw: st.DrawFn) -> Seed:
    folder, text = draw(seeds)
    i = draw(st.integers(0, max(len(text) - 1, 0)))
    kind = draw(st.sampled_from(["delete", "insert", "swap", "replace"]))
    ch = draw(st.sampled_from(GRAMMAR_CHARS) | st.characters())
    if kind == "delete":
        return folder, text[:i] + text[i + 1 :]
    if kind == "insert":
        return folder, text[:i] + ch + text[i:]
    if kind == "swap":
        return folder, text[:i] + text[i + 1 : i + 2] + text[i : i + 1] + text[i + 2 :]
    return folder, text[:i] + ch + text[i + 1 :]


@st.composite
def swapped_lines(draw: st.DrawFn) -> Seed:
    folder, text = draw(seeds)
    lines = text.split("\n")
    i, j = draw(st.integers(0, len(lines) - 1)), draw(st.integers(0, len(lines) - 1))
    lines[i], lines[j] = lines[j], lines[i]
    return folder, "\n".join(lines)


@st.composite
def duplicated_blocks(draw: st.DrawFn) -> Seed:
    folder, text = draw(seeds)
    lines = text.split("\n")
    start = draw(st.integers(0, len(lines) - 1))
    end = draw(st.integers(start, len(lines)))
    at = draw(st.integers(0, len(lines)))
    return folder, "\n".join(lines[:at] + lines[start:end] + lines[at:])


@FUZZ
@given(truncations())
def test_truncated_specs(workdir: Path, seed: Seed) -> None:
    folder, text = seed
    only_our_diagnostics(workdir, text.encode("utf-8"), folder)


@FUZZ
@given(single_edits())
def test_single_character_edits(workdir: Path, seed: Seed) -> None:
    folder, text = seed
    only_our_diagnostics(workdir, text.encode("utf-8", "surrogatepass"), folder)


@FUZZ
@given(swapped_lines())
def test_swapped_lines(workdir: Path, seed: Seed) -> None:
    folder, text = seed
    only_our_diagnostics(workdir, text.encode("utf-8"), folder)


@FUZZ
@given(duplicated_blocks())
def test_duplicated_blocks(workdir: Path, seed: Seed) -> None:
    folder, text = seed
    only_our_diagnostics(workdir, text.encode("utf-8"), folder)


@FUZZ
@given(st.binary(max_size=400), st.booleans())
def test_random_bytes(workdir: Path, data: bytes, with_header: bool) -> None:
    only_our_diagnostics(workdir, (b"hitab 1\n" if with_header else b"") + data)


# -- token soup ------------------------------------------------------------------------------

KEYWORDS = sorted(
    set(re.findall(r'"([a-z_]+)"', grammar_text()))
    | {"closest", "second_closest", "atomic", "feature", "all"}
)
PUNCTUATION = [
    "{",
    "}",
    "(",
    ")",
    ",",
    ":",
    "=",
    "->",
    ".",
    "_",
    "<",
    "<=",
    ">",
    ">=",
    "==",
    "!=",
    "+",
    "-",
    "*",
    "/",
    "#c\n",
]
NAMES = sorted(set(re.findall(r"\b[A-Z][A-Za-z0-9_]*\b", "\n".join(TEXTS))))
LITERALS = [
    "0",
    "1",
    "2",
    "7",
    "0.5",
    "1e3",
    '"HomeBase"',
    '"robot.hitab"',
    '"lib/agents.hitab"',
    '"fuzzed.hitab"',
    '""',
    "Start",
    "Done",
]
TOKENS = st.sampled_from(KEYWORDS + PUNCTUATION + NAMES + LITERALS)


@FUZZ
@given(st.lists(TOKENS, max_size=60), st.sampled_from([" ", "\n", "  \n\t"]))
def test_token_soup(workdir: Path, tokens: list[str], sep: str) -> None:
    only_our_diagnostics(workdir, ("hitab 1\n" + sep.join(tokens)).encode("utf-8"))


_TOP = re.compile(r"^(use|agent|target|behavior|controller|joint|group|transitions)\b", re.M)


def _declarations(text: str) -> list[str]:
    starts = [m.start() for m in _TOP.finditer(text)]
    return [text[a:b].rstrip() for a, b in zip(starts, [*starts[1:], len(text)], strict=False)]


DECLARATIONS = sorted({d for t in TEXTS for d in _declarations(t)})


@st.composite
def spliced_declarations(draw: st.DrawFn) -> str:
    """Whole declarations of real specs, in any number and order: these mostly parse, so the
    validator is what gets fuzzed."""
    return "hitab 1\n" + "\n".join(draw(st.lists(st.sampled_from(DECLARATIONS), max_size=30)))


@FUZZ
@given(spliced_declarations())
def test_spliced_declarations(workdir: Path, text: str) -> None:
    only_our_diagnostics(workdir, text.encode("utf-8"))


def test_unmutated_seeds_load_their_includes_in_the_work_folder(workdir: Path) -> None:
    # Otherwise every mutant would stop at E010 and the validator would go unfuzzed.
    assert len(SEEDS) >= 8
    for folder, text in SEEDS:
        path = workdir / folder / "fuzzed.hitab"
        path.write_text(text, "utf-8")
        assert check([str(path)]).errors == [], folder
