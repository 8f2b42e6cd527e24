"""The front door `hitabc.model.check`: the codes no committed file can show (E004, E006, E033), the
order and scope of what it reports, and the docs, whose examples are run here so that they
cannot rot."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from conftest import ROOT

from hitabc.core.codes import CODES
from hitabc.core.diagnostics import render_text
from hitabc.core.errors import SpecError
from hitabc.model.check import check, load_valid
from hitabc.model.loader import MAX_INCLUDE_DEPTH
from hitabc.syntax.parser import MAX_SOURCE_BYTES

FORMATIONS = ROOT / "specs" / "formations"
LANGUAGE = ROOT / "docs" / "language.md"
DIAGNOSTICS = ROOT / "docs" / "diagnostics.md"


def codes_at(result) -> list[tuple[str, int, int]]:
    return [(d.code, d.span.line, d.span.col) for d in result.diagnostics]


# -- codes that need a generated input ---------------------------------------------------------


def test_e004_file_too_large(tmp_path: Path) -> None:
    path = tmp_path / "big.hitab"
    path.write_bytes(b"hitab 1\n" + b"#" * MAX_SOURCE_BYTES)
    result = check([str(path)])
    assert codes_at(result) == [("E004", 1, 1)]
    assert str(MAX_SOURCE_BYTES) in result.diagnostics[0].message


def test_a_file_just_under_the_limit_is_read(tmp_path: Path) -> None:
    path = tmp_path / "big.hitab"
    path.write_bytes(b"hitab 1\n" + b"#" * (MAX_SOURCE_BYTES - 8))
    assert check([str(path)]).diagnostics == []


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_an_endless_include_is_cut_at_the_limit(tmp_path: Path) -> None:
    # Regression: the loader read the whole file before checking its size. Now a device is
    # refused before a byte is read: only regular files are specs.
    path = tmp_path / "zero.hitab"
    path.write_text('hitab 1\nuse "/dev/zero"\n')
    (d,) = check([str(path)]).diagnostics
    assert (d.code, d.span.line, d.span.col) == ("E010", 2, 5)
    assert d.message == "'/dev/zero' is a character device, not a regular file"


def test_e006_missing_root_file(tmp_path: Path) -> None:
    missing = str(tmp_path / "missing.hitab")
    (d,) = check([missing]).diagnostics
    assert (d.code, d.span.file, d.span.line, d.message) == ("E006", missing, 0, "no such file")


def test_e006_directory_as_root(tmp_path: Path) -> None:
    (d,) = check([str(tmp_path)]).diagnostics
    assert d.code == "E006" and "is a directory" in d.message


def test_e006_nul_in_root_path() -> None:
    (d,) = check(["bad\x00name.hitab"]).diagnostics
    assert d.code == "E006"


def test_e033_includes_nested_too_deeply(tmp_path: Path) -> None:
    n = MAX_INCLUDE_DEPTH + 2
    for i in range(n):
        nxt = f'use "d{i + 1:02}.hitab"\n' if i + 1 < n else ""
        (tmp_path / f"d{i:02}.hitab").write_text(f"hitab 1\n{nxt}")
    result = check([str(tmp_path / "d00.hitab")])
    (d,) = result.diagnostics
    assert d.code == "E033"
    assert Path(d.span.file).name == f"d{MAX_INCLUDE_DEPTH:02}.hitab" and d.span.line == 2


def test_includes_exactly_at_the_depth_limit_load(tmp_path: Path) -> None:
    n = MAX_INCLUDE_DEPTH + 1
    for i in range(n):
        nxt = f'use "d{i + 1:02}.hitab"\n' if i + 1 < n else ""
        (tmp_path / f"d{i:02}.hitab").write_text(f"hitab 1\n{nxt}")
    assert check([str(tmp_path / "d00.hitab")]).diagnostics == []


# -- what check() reports ---------------------------------------------------------------------


def test_every_error_of_a_file_is_reported_sorted(tmp_path: Path) -> None:
    path = tmp_path / "x.hitab"
    path.write_text(
        "hitab 1\n"
        "agent Robot { atomic Forwrd feature Obstacl }\n"
        "behavior B for Robt { states Forward }\n"
        "target T = closest(group Nobody)\n"
    )
    assert codes_at(check([str(path)])) == [
        ("E025", 2, 22),
        ("E025", 2, 37),
        ("E015", 3, 16),
        ("W103", 4, 8),
        ("E019", 4, 26),
    ]


def test_an_unreadable_include_stops_before_validation(tmp_path: Path) -> None:
    path = tmp_path / "x.hitab"
    path.write_text('hitab 1\nuse "missing.hitab"\nbehavior B for Nobody { states X }\n')
    assert [d.code for d in check([str(path)]).diagnostics] == ["E010"]


def test_lints_only_look_at_the_files_named(tmp_path: Path) -> None:
    lib = tmp_path / "lib.hitab"
    lib.write_text('hitab 1\ntarget Unused = marker "U"\n')
    main = tmp_path / "main.hitab"
    main.write_text('hitab 1\nuse "lib.hitab"\n')
    assert check([str(main)]).diagnostics == []
    assert [d.code for d in check([str(lib)]).diagnostics] == ["W103"]
    assert [d.code for d in check([str(main), str(lib)]).diagnostics] == ["W103"]


def test_a_file_given_twice_is_read_once(tmp_path: Path) -> None:
    path = tmp_path / "x.hitab"
    path.write_text(
        'hitab 1\ntarget Goal = marker "G"\nagent R { atomic MoveToward(X) }\n'
        "behavior B for R { states MoveToward(Goal) }\n"
    )
    assert check([str(path), str(path)]).diagnostics == []


def test_load_valid_raises_only_for_errors(tmp_path: Path) -> None:
    warn = tmp_path / "warn.hitab"
    warn.write_text('hitab 1\ntarget Unused = marker "U"\n')
    assert [d.code for d in load_valid([str(warn)]).diagnostics] == ["W103"]
    bad = tmp_path / "bad.hitab"
    bad.write_text("hitab 1\nbehavior B for Nobody { states X }\n")
    with pytest.raises(SpecError) as info:
        load_valid([str(bad)])
    assert [d.code for d in info.value.diagnostics] == ["E015"]


def test_a_library_of_targets_needs_no_controller(tmp_path: Path) -> None:
    # Regression: a target file with closest(group 2) and no controller failed on its own,
    # and so did a spec whose controllers have fewer groups than an unused library target.
    lib = tmp_path / "targets.hitab"
    lib.write_text("hitab 1\ntarget H = closest(group 0)\ntarget CM = closest(group 2)\n")
    assert [d.code for d in check([str(lib)]).diagnostics] == ["W103", "W103"]
    pair = tmp_path / "pair.hitab"
    pair.write_text(
        'hitab 1\nuse "targets.hitab"\nagent R { atomic MoveToward(X) }\n'
        "controller P { group 0 A: R group 1 B: R }\n"
        "behavior Follow for R { states MoveToward(H) }\n"
        "joint Go on P = (Follow, Follow)\nbehavior Lead for P { states Go }\n"
    )
    assert check([str(pair)]).diagnostics == []
    pair.write_text(pair.read_text().replace("MoveToward(H)", "MoveToward(CM)"))
    assert codes_at(check([str(pair)]))[0][0] == "E019"


# -- docs/language.md -------------------------------------------------------------------------

FENCE = re.compile(r"^```(?P<tag>[\w-]*)\n(?P<body>.*?)^```$", re.M | re.S)


def blocks(path: Path, tag: str) -> list[str]:
    return [m["body"] for m in FENCE.finditer(path.read_text("utf-8")) if m["tag"] == tag]


@pytest.fixture(scope="module")
def spec_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder holding the shipped formation specs, where doc examples are checked."""
    root = tmp_path_factory.mktemp("docs")
    for spec in FORMATIONS.glob("*.hitab"):
        shutil.copy(spec, root / spec.name)
    return root


def check_example(spec_dir: Path, text: str, monkeypatch: pytest.MonkeyPatch):
    monkeypatch.chdir(spec_dir)
    Path("example.hitab").write_text(text, "utf-8")
    return check(["example.hitab"])


LANGUAGE_BLOCKS = blocks(LANGUAGE, "hitab")


def test_language_reference_has_examples() -> None:
    assert len(LANGUAGE_BLOCKS) >= 15
    assert len(blocks(LANGUAGE, "hitab-fragment")) >= 1


@pytest.mark.parametrize("index", range(len(LANGUAGE_BLOCKS)))
def test_language_examples_validate_clean(
    spec_dir: Path, index: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    text = LANGUAGE_BLOCKS[index]
    assert text.lstrip().startswith(("hitab 1", "#")), "a complete spec starts with its header"
    result = check_example(spec_dir, text, monkeypatch)
    assert render_text(result.diagnostics, result.sources) == "0 error(s), 0 warning(s)"


def test_language_reference_shows_column_as_shipped() -> None:
    def code(text: str) -> list[str]:
        return [ln.split("#")[0].strip() for ln in text.split("\n") if ln.split("#")[0].strip()]

    shipped = (FORMATIONS / "column.hitab").read_text("utf-8")
    assert code(LANGUAGE_BLOCKS[0]) == code(shipped)


# -- docs/diagnostics.md ----------------------------------------------------------------------

HEADING = re.compile(r"^#{2,4} (?P<code>[EW]\d{3}): (?P<title>.+)$", re.M)


def diagnostic_sections() -> dict[str, str]:
    text = DIAGNOSTICS.read_text("utf-8")
    heads = list(HEADING.finditer(text))
    ends = [h.start() for h in heads[1:]] + [len(text)]
    return {h["code"]: text[h.end() : end] for h, end in zip(heads, ends, strict=True)}


def test_every_code_has_a_heading_and_every_heading_a_code() -> None:
    text = DIAGNOSTICS.read_text("utf-8")
    headed = [m["code"] for m in HEADING.finditer(text)]
    assert len(headed) == len(set(headed)), "a code is documented twice"
    assert set(headed) == set(CODES)


def test_headings_use_the_titles_of_codes_py() -> None:
    text = DIAGNOSTICS.read_text("utf-8")
    assert {m["code"]: m["title"] for m in HEADING.finditer(text)} == CODES


SECTIONS = diagnostic_sections()


def _section_blocks(body: str, tag: str) -> list[str]:
    return [m["body"] for m in FENCE.finditer(body) if m["tag"] == tag]


RUNNABLE = {code: body for code, body in SECTIONS.items() if _section_blocks(body, "hitab")}


def test_front_end_codes_have_runnable_examples() -> None:
    not_runnable = {"E003", "E004", "E006", "E033", "E034"}  # bytes, size, CLI, length
    front_end = {c for c in CODES if c.startswith("W") or int(c[1:]) < 40} | {"E041"}
    assert front_end - set(RUNNABLE) == not_runnable


@pytest.mark.parametrize("code", sorted(RUNNABLE))
def test_diagnostic_example_gives_its_code_and_the_output_shown(
    spec_dir: Path, code: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    body = RUNNABLE[code]
    (example,) = _section_blocks(body, "hitab")
    result = check_example(spec_dir, example, monkeypatch)
    assert code in {d.code for d in result.diagnostics}
    rendered = render_text(result.diagnostics, result.sources)
    for shown in _section_blocks(body, "text"):
        assert shown.rstrip("\n") in rendered, f"{code}: the output shown is not what hitabc says"
