"""The engine computes only the features a transition function reads (Engine._columns): a
tree reads the features its splits test, a constant none, k-NN all its inputs, an authored
rule those its conditions name. Runs are the same as with every feature computed."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hitabc.compiler.pipeline import library_from
from hitabc.learning.train import train_library
from hitabc.library.model import Slot
from hitabc.library.nodes import Const, FeatureAt, KnnArrays, Op, TreeArrays
from hitabc.runtime import engine as engine_module
from hitabc.runtime.engine import Engine
from hitabc.runtime.learned import features_read
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.transitions import condition_reads

ROOT = Path(__file__).resolve().parent.parent
FORMATIONS = ROOT / "specs" / "formations"


@pytest.fixture(scope="module")
def trained() -> RuntimeProgram:
    compiled = library_from(str(FORMATIONS / "formations.hitab"))
    return RuntimeProgram(train_library(compiled, [FORMATIONS / "demos"]))


def _slot(learner: str, **arrays: object) -> Slot:
    inputs = [{"feature": 3, "transform": "identity"}, {"feature": 1, "transform": "cos"}]
    doc = {"source": "trained", "learner": learner, "classes": ["A", "B"], "inputs": inputs}
    return Slot.from_json({**doc, **arrays})


def test_a_tree_reads_the_features_its_splits_test() -> None:
    # The root splits on input 1 (feature 1); its children are leaves.
    tree = TreeArrays((1, -1, -1), (2, -1, -1), (1, -2, -2), (0.5, -2.0, -2.0), (0, 0, 1))
    slot = _slot("tree", **tree.to_json())
    assert features_read(slot) == (1,)
    leaf = TreeArrays((-1,), (-1,), (-2,), (-2.0,), (1,))
    assert features_read(_slot("tree", **leaf.to_json())) == ()
    assert features_read(_slot("constant")) == ()
    knn = KnnArrays(1, ((0.0, 1.0),), (0,), (0.0, 0.0), (1.0, 1.0))
    assert features_read(_slot("knn", **knn.to_json())) == (1, 3)


def test_an_authored_condition_reads_the_features_it_names() -> None:
    when = Op("and", (Op(">", (FeatureAt(2), Const(1.0))), Op("not", (FeatureAt(0),))))
    assert condition_reads(when) == {0, 2}
    assert condition_reads(Const(1.0)) == set()


def _run(program: RuntimeProgram, entry: str, mids: int, seed: int, ticks: int) -> tuple:
    sc = build_scenario(program, entry, {"Mid": mids}, np.random.default_rng(seed))
    e = Engine(program, sc)
    for _ in range(ticks):
        e.step()
    return (
        e.world.pos.tobytes(),
        e.world.heading.tobytes(),
        e.agents.inst.tobytes(),
        e.agents.state.tobytes(),
        e.ctls.state.tobytes(),
    )


@pytest.mark.parametrize("entry", ["Column", "EchelonRight"])
def test_runs_equal_those_that_compute_every_feature(
    trained: RuntimeProgram, entry: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    fast = [_run(trained, entry, mids, seed, 400) for mids, seed in ((1, 5000), (6, 5001))]
    monkeypatch.setattr(Engine, "_columns", lambda self, inst, states: None)
    full = [_run(trained, entry, mids, seed, 400) for mids, seed in ((1, 5000), (6, 5001))]
    assert fast == full


def test_a_feature_not_built_in_is_computed_even_when_unread(
    trained: RuntimeProgram, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A user's feature may keep state of its own: it is never skipped."""
    sc = build_scenario(trained, "Column", {"Mid": 3}, np.random.default_rng(5002))
    e = Engine(trained, sc)
    inst = next(i for i in trained.instances if i.name.startswith("MoveBetweenAvoid"))
    idx = np.arange(2, e.world.n)
    e.agents.depth[:] = 0  # features read only the world here
    full = e.features(e.agents, inst, 0, idx, True)
    none_read = e.features(e.agents, inst, 0, idx, True, frozenset())
    assert np.all(none_read == 0.0) and np.any(full != 0.0)
    monkeypatch.setattr(engine_module, "BUILTIN_NAMES", frozenset())
    assert np.array_equal(e.features(e.agents, inst, 0, idx, True, frozenset()), full)


def test_a_caller_asking_for_every_feature_gets_every_feature(trained: RuntimeProgram) -> None:
    """The demonstrator and the studio ask for all of an instance's features inside a
    transit (a sample records every feature): the features computed for the instance's
    transition functions, some columns left 0, must not be handed to them."""
    checked = []

    class Probe(Engine):
        def _transit_group(self, stacks, idx, level, iid, s, is_agent):  # type: ignore[no-untyped-def]
            inst = self.program.instances[iid]
            if inst.transitions[s] is not None:
                got = self.features(stacks, inst, level, idx, is_agent)
                ready, self._ready = self._ready, {}
                want = self.features(stacks, inst, level, idx, is_agent)
                self._ready = ready
                checked.append(bool(ready))
                assert np.array_equal(got, want)
            super()._transit_group(stacks, idx, level, iid, s, is_agent)

    sc = build_scenario(trained, "Column", {"Mid": 8}, np.random.default_rng(5003))
    e = Probe(trained, sc)
    for _ in range(300):
        e.step()
    assert any(checked)  # some transits had features ready for several groups
