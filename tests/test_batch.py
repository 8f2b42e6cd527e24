"""Batched episodes run exactly as the same runs one at a time: the same ticks, Done flags,
final positions and headings, and the same judged outcomes (what `hitabc eval` reports) for
formation scenarios and for the forage and guard scenarios."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hitabc.compiler.pipeline import library_from
from hitabc.core.errors import RunError
from hitabc.runtime.batch import BatchEngine, merge_scenarios
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.simulate import (
    Episode,
    EpisodeSpec,
    Outcome,
    judge_many,
    run_episode,
    simulate,
    simulate_many,
)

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


def _without_seconds(outcomes: list[Outcome]) -> list[dict]:
    return [{k: v for k, v in vars(o).items() if k != "seconds"} for o in outcomes]


def _judged_alone_and_together(program: RuntimeProgram, specs: list[EpisodeSpec]) -> list:
    alone = [run_episode(program, sp)[0] for sp in specs]
    seen: list[Outcome] = []
    together = judge_many(program, specs, on_done=seen.append, batch_agents=10_000)
    assert [o.spec for o in together] == specs
    assert sorted(id(o) for o in seen) == sorted(id(o) for o in together)
    assert _without_seconds(together) == _without_seconds(alone)
    return alone


def test_judged_formation_batches_equal_runs_alone(program: RuntimeProgram) -> None:
    """Column and Row episodes of other sizes, seeds, limits and holds: some held, one never
    held long enough; they end at different ticks, so the batch drops finished ones."""
    specs = [
        EpisodeSpec("Column", {"Mid": m}, seed=s, steps=1500, scenario="Column")
        for m, s in ((3, 0), (3, 1), (1, 4), (6, 2))
    ]
    specs += [
        EpisodeSpec("Column", {"Mid": 2}, seed=9, steps=700, scenario="Column", hold=5000),
        EpisodeSpec("Column", {"Mid": 4}, seed=3, steps=900, scenario="Column", hold=20),
        EpisodeSpec("Row", {"Mid": 2}, seed=5, steps=1500, scenario="Row"),
    ]
    alone = _judged_alone_and_together(program, specs)
    assert any(o.success for o in alone) and not all(o.success for o in alone)
    assert len({o.steps for o in alone}) > 3


@pytest.mark.parametrize("name", ["forage", "guard"])
def test_judged_scenario_batches_equal_runs_alone(name: str) -> None:
    """Scenarios that lay out their own walled field, markers drawn from the seed, circle
    and box obstacles and grid, line or random placements."""
    lib = library_from(str(ROOT / "specs" / name / "trained.json"))
    program = RuntimeProgram(lib)
    scenario = name.capitalize()
    entry = lib.scenario_table()[scenario].entry
    specs = [EpisodeSpec(entry, {}, seed=s, scenario=scenario) for s in (0, 1, 5)]
    alone = _judged_alone_and_together(program, specs)
    assert all(o.success for o in alone)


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


def test_batches_are_cut_to_about_equal_agents() -> None:
    """pack_batches cuts each kind into the number of batches its agents are nearest to,
    of about equal agents, in order: no episode left over alone in a batch of its own."""
    from hitabc.runtime.batch import pack_batches

    def agents(sizes: list[int], limit: int = 2000, kinds: list[int] | None = None) -> list:
        batches = pack_batches(kinds or [0] * len(sizes), sizes, limit)
        assert sorted(i for b in batches for i in b) == list(range(len(sizes)))
        assert all(b == sorted(b) for b in batches)
        return [sum(sizes[i] for i in b) for b in batches]

    assert agents([102] * 20) == [2040]
    assert agents([102] * 30) == [1530, 1530]
    assert agents([102] * 40) == [2040, 2040]
    assert agents([5000, 10, 10]) == [5000, 20]
    assert agents([1] * 5, limit=0) == [1] * 5
    assert agents([10] * 1000) == [2000] * 5
    assert agents([102] * 4, kinds=[0, 1, 0, 1]) == [204, 204]
