"""Demonstration CSVs: the bad corpus gives exactly the diagnostics its .expect sidecars list
(code, row, column), the good corpus loads, and the documented examples are valid."""

from __future__ import annotations

import re
import shutil
from pathlib import Path
from typing import Any

import pytest
from conftest import CORPUS, ROOT, rel_id

from hitabc.compiler.pipeline import library_from
from hitabc.core.codes import CODES
from hitabc.core.errors import DemoError
from hitabc.learning.samples import (
    FIXED_COLUMNS,
    Sample,
    SampleKind,
    demo_files,
    load_demos,
    read_demo_file,
    write_demo_csv,
)

DEMOS = CORPUS / "demos"
BAD_DEMOS = sorted((DEMOS / "bad").glob("*.csv"))
GOOD_DEMOS = sorted((DEMOS / "good").glob("*.csv"))
COLUMN = ROOT / "specs" / "formations" / "column.hitab"


@pytest.fixture(scope="module")
def library() -> dict[str, Any]:
    return library_from(str(COLUMN))


def expected(path: Path) -> list[str]:
    """The `CODE ROW COL` lines of a file's .expect sidecar; `#` starts a comment line."""
    lines = path.with_suffix(".expect").read_text(encoding="utf-8").splitlines()
    return sorted(line.strip() for line in lines if line.strip() and not line.startswith("#"))


def test_every_bad_file_has_its_expectations() -> None:
    assert BAD_DEMOS
    sidecars = {p.stem for p in (DEMOS / "bad").glob("*.expect")}
    assert sidecars == {p.stem for p in BAD_DEMOS}


@pytest.mark.parametrize("path", BAD_DEMOS, ids=rel_id)
def test_bad_demo_gives_its_diagnostics(path: Path, library: dict[str, Any]) -> None:
    samples, diags = read_demo_file(path, library)
    assert samples == []
    got = sorted(f"{d.code} {d.span.line} {d.span.col}" for d in diags)
    assert got == expected(path), "\n".join(d.headline() for d in diags)
    for d in diags:
        assert d.code in CODES and d.is_error and d.span.file == str(path)


@pytest.mark.parametrize("path", GOOD_DEMOS, ids=rel_id)
def test_good_demo_loads_clean(path: Path, library: dict[str, Any]) -> None:
    samples, diags = read_demo_file(path, library)
    assert diags == [] and samples


def test_bom_and_crlf(library: dict[str, Any]) -> None:
    samples, _ = read_demo_file(DEMOS / "good" / "bom_crlf.csv", library)
    assert [(s.behavior, s.state, s.next_state, s.kind, s.values) for s in samples] == [
        ("GotoAvoid", "Start", "MoveToward", SampleKind.SWITCH, (8.5,)),
        ("GotoAvoid", "MoveToward", "MoveToward", SampleKind.CONTINUATION, (8.5,)),
        ("GotoAvoid", "MoveToward", "Done", SampleKind.SWITCH, (0.9,)),
    ]
    assert [s.line for s in samples] == [2, 3, 4]


def test_columns_in_any_order_and_values_in_feature_order(library: dict[str, Any]) -> None:
    samples, _ = read_demo_file(DEMOS / "good" / "quoted_header.csv", library)
    assert library["behaviors"]["AlignTailCol"]["features"] == [
        "TailProximal(H)",
        "TailAligned(Me, A, T)",
    ]
    assert samples[0].values == (30.0, 12.5) and samples[0].agent == "ctl"


def test_a_directory_reports_every_file_at_once(tmp_path: Path, library: dict[str, Any]) -> None:
    for name in ("unknown_state", "bad_numbers", "ragged"):
        shutil.copy(DEMOS / "bad" / f"{name}.csv", tmp_path)
    with pytest.raises(DemoError) as info:
        load_demos([tmp_path], library)
    files = {Path(d.span.file).stem for d in info.value.diagnostics}
    assert files == {"unknown_state", "bad_numbers", "ragged"}
    assert len(info.value.diagnostics) == 4 + 8 + 2


def test_missing_and_empty_directories(tmp_path: Path) -> None:
    with pytest.raises(DemoError) as info:
        demo_files([tmp_path / "nowhere"])
    assert [d.code for d in info.value.diagnostics] == ["E006"]
    with pytest.raises(DemoError) as info:
        demo_files([tmp_path])
    assert [d.code for d in info.value.diagnostics] == ["E060"]
    (tmp_path / "notes.txt").write_text("not a demo")
    with pytest.raises(DemoError):
        demo_files([tmp_path])


def test_written_demos_read_back_exactly(tmp_path: Path, library: dict[str, Any]) -> None:
    values = [(0.1,), (1 / 3,), (-2.5e-300,), (1e300,)]
    samples = [
        Sample("GotoAvoid", 3, i, "7", "MoveToward", "MoveToward", SampleKind.CONTINUATION, v)
        for i, v in enumerate(values)
    ]
    write_demo_csv(tmp_path / "GotoAvoid.csv", library, "GotoAvoid", samples)
    header = (tmp_path / "GotoAvoid.csv").read_text().splitlines()[0]
    assert header == ",".join([*FIXED_COLUMNS, "DistanceTo(X)"])
    demos = load_demos([tmp_path], library)
    assert [s.values for s in demos.samples["GotoAvoid"]] == values
    X, y = demos.for_state("GotoAvoid", "MoveToward")
    assert X.shape == (4, 1) and y == ["MoveToward"] * 4
    assert demos.counts() == {"GotoAvoid": {"MoveToward": 4}}


def test_quoted_feature_headers_are_written_and_read(
    tmp_path: Path, library: dict[str, Any]
) -> None:
    sample = Sample("AlignTailCol", 0, 0, "c", "Start", "InitHT", SampleKind.SWITCH, (3.0, -170.0))
    write_demo_csv(tmp_path / "AlignTailCol.csv", library, "AlignTailCol", [sample])
    assert '"TailAligned(Me, A, T)"' in (tmp_path / "AlignTailCol.csv").read_text()
    demos = load_demos([tmp_path / "AlignTailCol.csv"], library)
    assert demos.samples["AlignTailCol"][0].values == (3.0, -170.0)


def test_demo_codes_have_titles() -> None:
    for n in range(60, 70):
        assert CODES[f"E0{n}"]


def _block(doc: str, lang: str) -> str:
    text = (ROOT / "docs" / doc).read_text(encoding="utf-8")
    found = re.search(rf"```{lang}\n(.*?)```", text, re.S)
    assert found is not None
    return found.group(1)


def test_documented_csv_example_loads(tmp_path: Path, library: dict[str, Any]) -> None:
    (tmp_path / "GotoAvoid.csv").write_text(_block("demonstrations.md", "csv"))
    demos = load_demos([tmp_path], library)
    assert demos.counts() == {"GotoAvoid": {"MoveToward": 4, "Start": 2}}


def test_documented_python_example_runs(
    tmp_path: Path, library: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    (tmp_path / "demos").mkdir()
    monkeypatch.chdir(tmp_path)
    exec(_block("demonstrations.md", "python"), {"library": library})  # noqa: S102
    assert load_demos(["demos"], library).counts() == {"GotoAvoid": {"Start": 1}}
