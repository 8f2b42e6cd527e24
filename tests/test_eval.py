"""Evaluation fans runs out the same way with joblib and on a dask.distributed cluster, and
summarises them as the CLI reports."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from hitabc.compiler.pipeline import library_from
from hitabc.formations.evaluate import EvalPlan, evaluate, markdown_table, summarise

ROOT = Path(__file__).resolve().parents[1]
TRAINER = ROOT / "specs" / "formations" / "trainer" / "formations.hitab"


@pytest.fixture(scope="module")
def lib() -> dict:
    return library_from(str(TRAINER))


def plan(**kw: object) -> EvalPlan:
    return EvalPlan(["column"], [3], seeds=2, first_seed=0, steps=1500, **kw)  # type: ignore[arg-type]


def test_joblib_and_one_process_give_the_same_runs(lib: dict) -> None:
    one = evaluate(lib, plan(jobs=1))
    two = evaluate(lib, plan(jobs=2))
    strip = [{k: v for k, v in r.items() if k != "seconds"} for r in one]
    assert strip == [{k: v for k, v in r.items() if k != "seconds"} for r in two]
    assert [r["seed"] for r in one] == [0, 1]
    assert all(r["success"] for r in one)  # the trainer's own rules form the 3-Mid column


def test_a_dask_cluster_gives_the_same_runs(lib: dict) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        on_dask = evaluate(lib, plan(scheduler=cluster.scheduler_address))
    local = evaluate(lib, plan(jobs=1))
    assert [(r["seed"], r["success"], r["steps"]) for r in on_dask] == [
        (r["seed"], r["success"], r["steps"]) for r in local
    ]


def test_summary_and_table(lib: dict) -> None:
    rows = evaluate(lib, plan(jobs=1))
    (cell,) = summarise(rows)
    assert cell["formation"] == "column" and cell["mids"] == 3 and cell["runs"] == 2
    assert cell["success_rate"] == 1.0
    table = markdown_table([cell])
    assert table.splitlines()[2].startswith("| column | 3 | 2 | 100% |")


def test_eval_cli_writes_runs_summary_and_plots(tmp_path: Path) -> None:
    from click.testing import CliRunner

    from hitabc.cli import cli

    out = tmp_path / "eval"
    result = CliRunner().invoke(
        cli,
        [
            "eval",
            str(TRAINER),
            "--formation",
            "column",
            "--mids",
            "3",
            "--seeds",
            "1",
            "--steps",
            "1500",
            "-o",
            str(out),
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    summary = json.loads(result.output)
    assert summary["runs"] == 1 and summary["summary"][0]["success_rate"] == 1.0
    for name in ("runs.csv", "summary.md", "success.png", "steps.png"):
        assert (out / name).stat().st_size > 0
