"""The sample table of docs/results.md is the shipped demonstrations counted: only the
behaviors the four formations run, each row as a switch, a continuation, a tick before or a
correction (scripts/count_samples.py)."""

from __future__ import annotations

import importlib.util
import re

from conftest import ROOT

from hitabc.compiler.pipeline import library_from

RESULTS = ROOT / "docs" / "results.md"


def _counter_module():  # type: ignore[no-untyped-def]
    spec = importlib.util.spec_from_file_location(
        "count_samples", ROOT / "scripts" / "count_samples.py"
    )
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_results_table_is_the_shipped_demonstrations_counted() -> None:
    counter = _counter_module()
    table = counter.table(counter.count())
    assert table in RESULTS.read_text("utf-8")


def test_the_table_counts_exactly_the_behaviors_the_formations_run() -> None:
    counter = _counter_module()
    library = library_from(str(ROOT / "specs" / "formations" / "formations.hitab"))
    run = {i["behavior"] for i in library["instances"]}
    shipped = {p.stem for p in (ROOT / "specs" / "formations" / "demos").glob("*.csv")}
    assert set(counter.count()) == shipped & run
    assert shipped - run == counter.UNUSED


def test_every_row_is_counted_once() -> None:
    counter = _counter_module()
    counts = counter.count()
    for behavior, kinds in counts.items():
        path = ROOT / "specs" / "formations" / "demos" / f"{behavior}.csv"
        rows = len(path.read_text("utf-8").splitlines()) - 1
        assert kinds.total() == rows, behavior
    total = re.search(
        r"\*\*all behaviors the formations run\*\* \| - \| \*\*(\d+)\*\*",
        RESULTS.read_text("utf-8"),
    )
    assert total is not None and int(total[1]) == sum(k.total() for k in counts.values())
