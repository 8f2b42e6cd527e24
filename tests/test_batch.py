"""Batched episodes run exactly as the same runs one at a time: the same ticks, Done flags,
final positions and headings, and the same evaluation rows."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hitabc.compiler.pipeline import library_from
from hitabc.core.errors import RunError
from hitabc.formations.formation_eval import EvalJob, run_job, run_jobs
from hitabc.runtime.batch import BatchEngine, merge_scenarios
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.simulate import Episode, simulate, simulate_many

ROOT = Path(__file__).resolve().parents[1]
TRAINER = ROOT / "specs" / "formations" / "trainer" / "formations.hitab"


@pytest.fixture(scope="module")
def lib() -> dict:
    return library_from(str(TRAINER))


@pytest.fixture(scope="module")
def program(lib: dict) -> RuntimeProgram:
    return RuntimeProgram(lib)


def episodes() -> list[Episode]:
    """Episodes of different sizes (so different fields and goals), seeds and lengths."""
    return [
        Episode("Column", {"Mid": 1}, seed=3, steps=400),
        Episode("Column", {"Mid": 5}, seed=0, steps=250),
        Episode("Row", {"Mid": 2}, seed=7, steps=300),
        Episode("Column", {"Mid": 3}, seed=11, steps=500),
        Episode("Row", {"Mid": 8}, seed=2, steps=200, area=16.0),
        Episode("Column", {"Mid": 12}, seed=5, steps=300, area=16.0),
    ]


def test_batched_and_single_runs_end_the_same(program: RuntimeProgram) -> None:
    eps = episodes()
    alone = simulate_many(program, eps, batch_agents=0)
    together = simulate_many(program, eps, batch_agents=10_000)
    assert [r.episode for r in together] == eps
    for a, b in zip(alone, together, strict=True):
        assert (a.steps, a.done) == (b.steps, b.done)
        np.testing.assert_array_equal(a.pos, b.pos)
        np.testing.assert_array_equal(a.heading, b.heading)


def test_a_one_episode_batch_is_simulate(program: RuntimeProgram) -> None:
    ep = episodes()[3]
    [r] = simulate_many(program, [ep])
    ref = simulate(program, ep.entry, dict(ep.counts), ep.steps, seed=ep.seed)
    assert (r.steps, r.done) == (ref.steps, ref.done)
    np.testing.assert_array_equal(r.pos, ref.engine.world.pos)


def test_batched_evaluation_rows_equal_single_runs(lib: dict) -> None:
    jobs = [EvalJob("column", m, s, 1500) for m, s in ((3, 0), (3, 1), (1, 4), (6, 2))]
    jobs.append(EvalJob("row", 2, 5, 1500, check_every=7))
    single = [run_job(lib, j) for j in jobs]
    batched = run_jobs(lib, jobs, batch_agents=10_000)
    drop = {"seconds"}
    assert [{k: v for k, v in r.items() if k not in drop} for r in batched] == [
        {k: v for k, v in r.items() if k not in drop} for r in single
    ]
    assert any(r["success"] for r in single)


def test_dropping_finished_episodes_keeps_the_others_running(program: RuntimeProgram) -> None:
    rng = np.random.default_rng
    scenarios = [build_scenario(program, "Column", {"Mid": m}, rng(s)) for m, s in ((2, 1), (4, 2))]
    alone = build_scenario(program, "Column", {"Mid": 4}, rng(2))
    batch = BatchEngine.build(program, scenarios)
    single = BatchEngine.build(program, [alone])
    for _ in range(40):
        batch.step()
        single.step()
    batch = batch.compact(np.array([False, True]))
    for _ in range(60):
        batch.step()
        single.step()
    np.testing.assert_array_equal(batch.world.pos, single.world.pos)
    assert batch.done().tolist() == single.done().tolist()


def test_episodes_of_other_entries_do_not_share_a_batch(program: RuntimeProgram) -> None:
    rng = np.random.default_rng
    mixed = [
        build_scenario(program, "Column", {"Mid": 1}, rng(0)),
        build_scenario(program, "Row", {"Mid": 1}, rng(0)),
    ]
    with pytest.raises(
        RunError, match=r"episode 1 runs 'FormRow\(A=Goal\)', the batch 'FormCol\(A=Goal\)'"
    ):
        merge_scenarios(mixed)
