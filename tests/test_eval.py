"""Evaluation runs scenarios across agent counts and seeds the same way with joblib and on a
dask.distributed cluster, judges each run by its scenario's success test with the hold, and
summarises the runs as the CLI reports; an interrupted sweep resumes from its runs.csv."""

from __future__ import annotations

import csv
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
    return EvalPlan(["Column"], [{"Mid": 3}], seeds=2, first_seed=0, steps=1500, **kw)  # type: ignore[arg-type]


def strip(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "seconds"} for r in rows]


def test_joblib_and_one_process_give_the_same_runs(lib: dict) -> None:
    one = evaluate(lib, plan(jobs=1))
    two = evaluate(lib, plan(jobs=2))
    assert strip(one) == strip(two)
    assert [r["seed"] for r in one] == [0, 1]
    # The trainer's own rules form the 3-Mid column and hold it for the scenario's 300 ticks.
    assert all(r["success"] and r["reason"] == "held" and r["hold"] == 300 for r in one)
    assert all(r["steps"] == r["success_tick"] + 299 for r in one)


def test_formation_names_name_their_scenarios(lib: dict) -> None:
    rows = evaluate(lib, EvalPlan(["column"], [3], seeds=1, steps=1500))
    assert rows[0]["scenario"] == "Column" and rows[0]["agents"] == "Mid=3"


def test_a_run_that_meets_the_test_and_breaks_fails_with_its_reason(lib: dict) -> None:
    (row,) = evaluate(lib, EvalPlan(["Column"], [{"Mid": 3}], seeds=1, steps=1500, hold=5000))
    assert not row["success"]
    assert row["first_met"] != "" and "step limit" in row["reason"]
    (cell,) = summarise([row])
    assert cell["success"] == 0.0 and cell["failures"] == {"held too short": 1}


def test_a_dask_cluster_gives_the_same_runs(lib: dict) -> None:
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        on_dask = evaluate(lib, plan(scheduler=cluster.scheduler_address))
    local = evaluate(lib, plan(jobs=1))
    assert strip(on_dask) == strip(local)


def test_summary_and_table(lib: dict) -> None:
    rows = evaluate(lib, plan(jobs=1))
    (cell,) = summarise(rows)
    assert cell["scenario"] == "Column" and cell["agents"] == "Mid=3" and cell["runs"] == 2
    assert cell["success"] == 1.0 and cell["failures"] == {}
    table = markdown_table([cell])
    assert table.splitlines()[2].startswith("| Column | Mid=3 | 2 | 100% |")


def _eval(args: list[str]) -> dict:
    from click.testing import CliRunner

    from hitabc.cli import cli

    result = CliRunner().invoke(cli, ["eval", str(TRAINER), *args, "--json"])
    assert result.exit_code == 0, result.output
    return json.loads(result.stdout)  # stderr: the seed protocol's warning


def test_eval_cli_writes_runs_summary_and_plots(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    summary = _eval(
        [
            "--scenario",
            "Column",
            "--agents",
            "Mid=3",
            "--seeds",
            "1",
            "--steps",
            "1500",
            "-o",
            str(out),
        ]
    )
    assert summary["runs"] == 1 and summary["summary"][0]["success"] == 1.0
    for name in ("runs.csv", "summary.md", "Column.png"):
        assert (out / name).stat().st_size > 0


def test_resume_keeps_finished_runs_and_runs_the_others(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    args = ["--scenario", "Column", "--agents", "Mid=1", "--steps", "1500", "-o", str(out)]
    first = _eval([*args, "--seeds", "2"])
    assert first["runs"] == 2 and first["resumed"] == 0
    # An interrupted sweep: the second run's row never written.
    lines = (out / "runs.csv").read_text().splitlines()
    (out / "runs.csv").write_text("\n".join(lines[:2]) + "\n")
    again = _eval([*args, "--seeds", "3", "--resume"])
    assert again["runs"] == 3 and again["resumed"] == 1
    with (out / "runs.csv").open() as fh:
        assert [r["seed"] for r in csv.DictReader(fh)] == ["0", "1", "2"]


def test_batches_go_out_heaviest_first() -> None:
    """Workers take the batches in turn, the large teams' first (most agents, most ticks);
    a scenario's runs stay together in batches of about equal agents, cut smaller only to
    keep every worker busy, and every run is in one."""
    from hitabc.formations.evaluate import EvalJob, _batches

    jobs = [
        EvalJob(name, name, {"Mid": mids}, seed)
        for name in ("Column", "Row")
        for mids in (1, 5, 20, 50, 100)
        for seed in range(20)
    ]
    shares = _batches(jobs, 2)
    agents = [sum(j.counts["Mid"] + 2 for j in share) for share in shares]
    assert len(shares) == 4 and max(agents) < 1.1 * min(agents)
    assert all(len({j.scenario for j in share}) == 1 for share in shares)
    sizes = [[j.counts["Mid"] for j in share] for share in shares]
    assert sizes[0] == sizes[1] and set(sizes[0]) == {100}
    work = [sum((m + 2) ** 2 for m in s) for s in sizes]
    assert work == sorted(work, reverse=True)
    few = _batches(jobs[80:100], 2)  # one cell of 20 runs of 102 agents, two workers
    assert [len(share) for share in few] == [10, 10]
    assert sorted(j.seed * 1000 + j.counts["Mid"] for s in shares for j in s) == sorted(
        j.seed * 1000 + j.counts["Mid"] for j in jobs
    )
