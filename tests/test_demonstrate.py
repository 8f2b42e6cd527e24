"""The scripted demonstrator: what it records in training mode and in testing mode."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from conftest import ROOT, run_cli

from hitabc.compiler.pipeline import library_from
from hitabc.learning.demonstrate import Demonstrator, DemoPlan, _DemoEngine
from hitabc.learning.samples import Sample, SampleKind
from hitabc.runtime.program import RuntimeProgram

TRAINER = ROOT / "specs" / "formations" / "trainer" / "column.hitab"


@pytest.fixture(scope="module")
def program() -> RuntimeProgram:
    return RuntimeProgram(library_from(str(TRAINER)))


def demonstrate(program: RuntimeProgram, behavior: str, **plan: object) -> Demonstrator:
    demo = Demonstrator(program, DemoPlan(behavior, "Column", {"Mid": 3}, **plan))
    demo.run()
    return demo


def trainer_choice(
    program: RuntimeProgram, behavior: str, state: str, features: list[float]
) -> str:
    """The state the trainer's rules pick in STATE at FEATURES."""
    inst = next(i for i in program.instances if i.behavior == behavior)
    s = [st.name for st in inst.states].index(state)
    X = np.asarray([features], dtype=np.float64)
    t = _DemoEngine._choose(inst.transitions[s], inst.label_index[s], X, s)[0]
    return inst.states[int(t)].name


def before_pairs(samples: list[Sample]) -> list[tuple[Sample, Sample]]:
    """(continuation, switch) pairs: the same agent and state, the tick before."""
    return [
        (a, b)
        for a, b in zip(samples, samples[1:], strict=False)
        if a.kind == "continuation"
        and b.kind == "switch"
        and a.agent == b.agent
        and a.state == a.next_state == b.state
        and a.step == b.step - 1
        and a.episode == b.episode
    ]


@pytest.mark.parametrize("behavior", ["AlignTailCol", "KeepDistance"])
def test_every_switch_is_bracketed_by_the_tick_before(
    program: RuntimeProgram, behavior: str
) -> None:
    demo = demonstrate(program, behavior, episodes=2, rounds=1, steps=1500, before_samples=True)
    switches = [s for s in demo.samples if s.kind == "switch" and s.state != "Start"]
    pairs = before_pairs(demo.samples)
    assert switches and pairs
    # Every switch out of a state the agent had already been in a tick has its "not yet":
    # the features of the tick before, at which the trainer's rules keep the state.
    bracketed = {id(b) for _, b in pairs}
    for sw in switches:
        if id(sw) not in bracketed:  # entered that state on the tick before: nothing to pair
            entered = [
                s
                for s in demo.samples
                if s.episode == sw.episode
                and s.agent == sw.agent
                and s.next_state == sw.state
                and s.step == sw.step - 1
            ]
            assert entered, sw
    for before, switch in pairs:
        assert trainer_choice(program, behavior, before.state, before.values) == before.state
        assert trainer_choice(program, behavior, switch.state, switch.values) == switch.next_state
        assert before.values != switch.values


def test_without_before_samples_no_switch_is_bracketed(program: RuntimeProgram) -> None:
    demo = demonstrate(program, "AlignTailCol", episodes=2, rounds=1, steps=1500)
    assert not before_pairs(demo.samples)
    assert any(s.kind == "switch" for s in demo.samples)


def test_training_episodes_set_the_first_round_only(program: RuntimeProgram) -> None:
    demo = demonstrate(
        program,
        "AlignTailCol",
        episodes=3,
        training_episodes=1,
        rounds=3,
        steps=1500,
        before_samples=True,
    )
    episodes = Counter(s.episode for s in demo.samples)
    # Round 1 is episode 0 alone; testing rounds start at episode 3 (3 a round).
    assert min(episodes) == 0 and not {1, 2} & set(episodes)
    assert demo.rounds_run >= 2
    assert all(e >= 3 for e in episodes if e != 0)
    first = [s for s in demo.samples if s.episode == 0]
    assert {s.kind for s in first} <= {"switch", "continuation"}


def test_a_longer_first_round_keeps_episode_numbers_apart(program: RuntimeProgram) -> None:
    demo = demonstrate(
        program, "AlignTailCol", episodes=1, training_episodes=3, rounds=3, steps=1500
    )
    seen = {(s.episode, s.step, s.state, s.next_state) for s in demo.samples}
    assert len(seen) == len(demo.samples)
    episodes = sorted({s.episode for s in demo.samples})
    assert episodes[:3] == [0, 1, 2] and len(episodes) > 3  # testing rounds corrected
    assert all(e >= 3 for e in episodes[3:])
    # The testing rounds start at episode 3, 6, ... (3 numbers a round).
    assert all(e % 3 == 0 for e in episodes[3:])


def test_demonstrate_command_takes_the_new_options(tmp_path: Path) -> None:
    out = tmp_path / "AlignTailCol.csv"
    result = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "AlignTailCol",
        "-e",
        "Column",
        "--episodes",
        "2",
        "--training-episodes",
        "1",
        "--rounds",
        "1",
        "--before",
        "--corrections",
        "1",
        "-o",
        str(out),
    )
    assert result.exit_code == 0, result.output
    rows = out.read_text().splitlines()
    assert rows[0].startswith("behavior,episode,step,agent,state,next_state,kind")
    assert {r.split(",")[1] for r in rows[1:]} == {"0"}  # one training episode
    bad = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "AlignTailCol",
        "-e",
        "Column",
        "--training-episodes",
        "-1",
        "-o",
        str(out),
    )
    assert bad.exit_code == 2 and "--training-episodes" in bad.output
    # No training episode and no coverage episode would record nothing to learn from.
    out.write_text("kept\n")
    bad = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "AlignTailCol",
        "-e",
        "Column",
        "--training-episodes",
        "0",
        "-o",
        str(out),
    )
    assert bad.exit_code == 2
    assert "0 training episodes records nothing without --cover N" in bad.output
    assert out.read_text() == "kept\n"
    bad = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "AlignTailCol",
        "-e",
        "Column",
        "--grace",
        "-1",
        "-o",
        str(out),
    )
    assert bad.exit_code == 2 and "--grace" in bad.output
    result = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "AlignTailCol",
        "-e",
        "Column",
        "--episodes",
        "1",
        "--rounds",
        "1",
        "--before",
        "--skip-known",
        "-o",
        str(out),
    )
    assert result.exit_code == 0, result.output
    assert out.read_text().startswith("behavior,episode,step")


def test_zero_training_episodes_shows_each_rule_once(program: RuntimeProgram) -> None:
    """--training-episodes 0 --cover N: the first round is coverage episodes only, so each
    rule of the trainer is demonstrated by one switch (with its tick before and its
    continuation), however often the episodes make it."""
    demo = demonstrate(
        program,
        "FormCol",
        episodes=1,
        training_episodes=0,
        rounds=1,
        steps=1500,
        before_samples=True,
        cover_episodes=4,
    )
    switches = [(s.state, s.next_state) for s in demo.samples if s.kind == "switch"]
    assert switches and len(switches) == len(set(switches))
    assert set(switches) <= demo.rules
    # Everything but restarting a formed column (which no scattered start shows).
    assert demo.uncovered() == [("Start", "Done")]
    assert {s.kind for s in demo.samples} == {"switch", "continuation"}
    assert len(demo.samples) < 3 * len(switches) + 1


class _Learner:
    """A stand-in for a learned transition function: the trainer's own rules for one state,
    `late` ticks late (it leaves once the trainer's rules have said so that many ticks in a
    row), or, with `always`, a learner that leaves for that state at every tick."""

    def __init__(self, inst: object, s: int, late: int = 0, always: str | None = None) -> None:
        self.fn = inst.transitions[s]
        self.labels = [inst.states[i].name for i in inst.label_index[s]]
        self.late, self.streak = late, 0
        if always is not None:
            self.labels = [always]
        self.always = always

    def next_states(self, X: np.ndarray) -> np.ndarray:
        if self.always is not None:
            return np.zeros(len(X), dtype=np.int64)
        choice = self.fn.next_states(X)
        if choice[0] < 0:
            self.streak = 0
            return choice
        self.streak += 1
        if self.streak <= self.late:
            return np.full(len(X), -1, dtype=np.int64)
        self.streak = 0
        return choice


def _testing_round(
    program: RuntimeProgram, grace: int, **learners: dict[str, object]
) -> list[Sample]:
    """The samples of three testing-mode episodes of RoughTailAt (LineDrill's Tail: it
    circles either way round) whose learner is the trainer's rules `late` ticks late, except
    the states given an `always` learner."""
    demo = Demonstrator(
        program, DemoPlan("RoughTailAt", "LineDrill", {"Mid": 3}, steps=1500, grace=grace)
    )
    inst = next(i for i in program.instances if i.behavior == "RoughTailAt")
    names = [st.name for st in inst.states]
    late = learners.pop("late", 1)
    demo.learned = {
        name: _Learner(inst, s, late=late, **learners.get(name, {}))
        for s, name in enumerate(names)
        if inst.transitions[s] is not None
    }
    for seed in range(3):
        demo._episode(seed, seed)
    return demo.samples


def test_grace_lets_a_learner_a_tick_late_pass(program: RuntimeProgram) -> None:
    # Without grace, each late switch is a correction (the trainer's "now", a tick early).
    strict = _testing_round(program, grace=0)
    assert strict and all(s.kind == "switch" for s in strict)
    # With grace the trainer waits, sees the learner catch up, and records nothing.
    assert _testing_round(program, grace=2) == []
    # Later than the grace: corrected, with the features of the tick the trainer would have
    # switched (the first tick of the disagreement).
    slow = _testing_round(program, grace=2, late=4)
    assert slow and all(s.kind == "switch" for s in slow)
    assert {(s.state, s.next_state) for s in slow} <= {
        ("Start", "InitHT"),
        ("InitHT", "Choose"),
        ("Choose", "AlignTail"),
        ("Choose", "AlignTailNeg"),
        ("AlignTail", "Done"),
        ("AlignTailNeg", "Done"),
    }


@pytest.mark.parametrize(
    "grace, wrong",
    [
        # Leaves AlignTail for AlignTailNeg and comes straight back each tick: it agrees with
        # the trainer every other tick, but has not caught up.
        (2, {"AlignTail": "AlignTailNeg", "AlignTailNeg": "AlignTail"}),
        # Ends the behavior early (AlignTail -> Done at once): gone before any grace ran out (its
        # parent moves on), so it is corrected when it finishes, with the features of the tick
        # it went wrong.
        (50, {"AlignTail": "Done", "AlignTailNeg": "Done"}),
    ],
    ids=["flickers", "finishes"],
)
def test_grace_still_corrects(program: RuntimeProgram, grace: int, wrong: dict[str, str]) -> None:
    samples = _testing_round(
        program, grace=grace, late=0, **{state: {"always": to} for state, to in wrong.items()}
    )
    kept = [s for s in samples if s.state in ("AlignTail", "AlignTailNeg")]
    assert kept and all(s.kind == "continuation" and s.next_state == s.state for s in kept)


def test_a_correction_hands_the_agent_the_trainers_state(program: RuntimeProgram) -> None:
    """Testing mode: where the trainer corrects, the agent takes the trainer's state, so a
    state the learner never picks is still entered (and demonstrated there)."""
    from hitabc.learning.learners import fit_slot
    from hitabc.library.model import Slot
    from hitabc.runtime.transitions import transition_function

    demo = Demonstrator(
        program, DemoPlan("RoughTailAt", "LineDrill", {"Mid": 3}, episodes=1, steps=1500)
    )
    states = demo.base.states
    types = demo.base.feature_types

    def learned(label: str, X: list[list[float]], targets: list[str]) -> object:
        slot = fit_slot(np.asarray(X), targets, states, types)
        return transition_function(Slot.from_json(slot), f"RoughTailAt.{label}")

    # Features: TailProximal(H), TailAligned(Me, A, T). A learner that stops the Tail when
    # it is near, as the trainer does, but then always circles counter-clockwise: it never
    # picks AlignTail itself.
    demo.learned = {
        "Start": learned("Start", [[0.0, 0.0]], ["InitHT"]),
        "InitHT": learned("InitHT", [[2.6, 0.0], [2.4, 0.0]], ["InitHT", "Choose"]),
        "Choose": learned("Choose", [[0.0, 0.0]], ["AlignTailNeg"]),
    }
    for seed in range(6):
        demo._episode(seed, seed)
    corrections = [s for s in demo.samples if s.state == "Choose"]
    assert any(s.next_state == "AlignTail" for s in corrections)
    # ... and the Tail then circled clockwise: AlignTail's own switches were demonstrated.
    assert any(s.state == "AlignTail" and s.next_state == "Done" for s in demo.samples)


def test_coverage_episodes_record_each_missing_rule_once(program: RuntimeProgram) -> None:
    demo = demonstrate(
        program,
        "SpreadBetween",
        episodes=1,
        rounds=1,
        steps=1500,
        before_samples=True,
        cover_episodes=6,
    )
    assert ("Centre", "Open") in demo.rules and ("Open", "Rejoin") in demo.rules
    assert all(a != b for a, b in demo.rules)
    first = {(s.state, s.next_state) for s in demo.samples if s.episode == 0 and s.kind == "switch"}
    later = [(s.state, s.next_state) for s in demo.samples if s.episode > 0 and s.kind == "switch"]
    assert 1 <= demo.cover_episodes_run <= 6
    # Each switch of a coverage episode shows a rule for the first time, and only once.
    assert later and len(later) == len(set(later)) and not set(later) & first
    assert set(later) <= demo.rules
    assert demo.uncovered() == sorted(demo.rules - first - set(later))
    # Every coverage sample is a new switch, its tick before or its continuation.
    for s in demo.samples:
        if s.episode > 0:
            assert s.kind in {"switch", "continuation"}


def test_demonstrate_names_the_rules_it_never_showed(tmp_path: Path) -> None:
    out = tmp_path / "FormCol.csv"
    result = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "FormCol",
        "-e",
        "Column",
        "--episodes",
        "1",
        "--rounds",
        "1",
        "--cover",
        "1",
        "-o",
        str(out),
    )
    assert result.exit_code == 0, result.output
    # Restarting an already formed column is never seen in an episode that starts scattered.
    assert "note: FormCol: rules never demonstrated in training mode:" in result.output
    assert "Start -> Done" in result.output
    bad = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "FormCol",
        "-e",
        "Column",
        "--cover",
        "-1",
        "-o",
        str(out),
    )
    assert bad.exit_code == 2 and "--cover" in bad.output


def test_a_correction_is_not_recorded_twice(program: RuntimeProgram) -> None:
    """Corrected back into AlignTail, the Tail takes a tick to start circling, and the
    learner's same mistake at the same features is corrected again: only once recorded."""
    samples = _testing_round(
        program, grace=0, late=0, AlignTail={"always": "Done"}, AlignTailNeg={"always": "Done"}
    )
    keys = [(s.state, s.next_state, tuple(round(v, 6) for v in s.values)) for s in samples]
    assert samples and len(keys) == len(set(keys))


def test_skip_known_records_only_what_the_learner_would_get_wrong(program: RuntimeProgram) -> None:
    """--skip-known: in training mode (the trainer drives, so the episodes are the same) a
    sample is recorded only where the transitions learned from the samples so far would
    choose otherwise; one set aside is recorded later if a later sample makes them get it
    wrong. So the learner of the lean session reproduces every sample of the full one."""
    plan = dict(episodes=2, rounds=1, steps=1500, before_samples=True)
    full = demonstrate(program, "AlignTailCol", **plan)
    lean = demonstrate(program, "AlignTailCol", skip_known=True, **plan)
    kinds = Counter(s.kind for s in lean.samples)
    assert kinds["switch"] and kinds["continuation"]
    assert len(lean.samples) < 0.8 * len(full.samples)
    key = lambda s: (s.episode, s.step, s.state, s.next_state, tuple(s.values))  # noqa: E731
    assert {key(s) for s in lean.samples} <= {key(s) for s in full.samples}
    inst = next(i for i in program.instances if i.behavior == "AlignTailCol")
    names = [st.name for st in inst.states]
    for s in full.samples:
        got = lean.predict(inst, names.index(s.state), np.asarray(s.values))
        assert names[got] == s.next_state, s
    # In the order of their ticks, the tick before a switch first.
    assert [(s.episode, s.step) for s in lean.samples] == sorted(
        (s.episode, s.step) for s in lean.samples
    )
    assert before_pairs(lean.samples)


def test_skip_known_learner_stays_in_a_state_it_has_no_samples_of(program: RuntimeProgram) -> None:
    demo = Demonstrator(program, DemoPlan("AlignTailCol", "Column", {"Mid": 3}, skip_known=True))
    inst = next(i for i in program.instances if i.behavior == "AlignTailCol")
    s = [st.name for st in inst.states].index("InitHT")
    assert demo.predict(inst, s, np.array([1.0, 90.0])) == s
    demo.samples.append(
        Sample(
            demo.plan.behavior, 0, 5, "0", "InitHT", "AlignTailNeg", SampleKind.SWITCH, (1.0, -90.0)
        )
    )
    demo.models.clear()  # what recording a sample does for its state
    t = [st.name for st in inst.states].index("AlignTailNeg")
    assert demo.predict(inst, s, np.array([9.0, 90.0])) == t  # one sample: it switches


def test_the_tick_before_leaving_a_sat_in_done_is_the_trainers_done(
    program: RuntimeProgram,
) -> None:
    """A restarted FormCol sits in Done (Start -> Done each tick, while its own flag
    `Finished` is set); when its features say otherwise (here the flag read as 0) it starts
    forming again. The tick before that switch is the trainer saying "done", not "stay in
    Start": recorded as a continuation it would contradict the trainer's own rule at the
    same features (and teach a tree a Start it never leaves). The recording rule is driven
    directly with the features of each tick."""
    from hitabc.runtime.scenario import build_scenario

    demo = Demonstrator(program, DemoPlan("FormCol", "Column", {"Mid": 3}, before_samples=True))
    scenario = build_scenario(program, "Column", {"Mid": 3}, np.random.default_rng(5000))
    engine = _DemoEngine(program, scenario, demo, 0)
    iid = next(i for i, inst in enumerate(program.instances) if inst.behavior == "FormCol")
    inst = program.instances[iid]
    start = [st.name for st in inst.states].index("Start")
    # features: Done, HeadDone, Finished; the controller is node 0
    formed, broken = [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]
    for tick, x in enumerate([formed, formed, formed, broken, formed], start=1):
        engine.tick = tick
        X = np.asarray([x])
        trainer = engine._choose(inst.transitions[start], inst.label_index[start], X, start)
        engine._record_switches(np.array([0]), X, inst, start, trainer, iid)
    got = [(s.state, s.next_state, s.kind, s.step) for s in demo.samples]
    assert got[:2] == [("Start", "Done", "switch", 1), ("Start", "AlignTailCol", "switch", 4)]
    for s in demo.samples:  # the trainer reproduces its own recording
        assert trainer_choice(program, "FormCol", s.state, list(s.values)) == s.next_state


def test_stay_goes_on_after_the_entry_is_done(program: RuntimeProgram) -> None:
    """--stay: the controller's Done is shown as a state to stay in (Start -> Done)."""
    plain = demonstrate(program, "FormCol", episodes=1, rounds=1, steps=1500, seed=5000)
    stay = demonstrate(program, "FormCol", episodes=1, rounds=1, steps=1500, seed=5000, stay=20)
    pairs = {(s.state, s.next_state) for s in stay.samples}
    assert ("Start", "Done") in pairs
    assert ("Start", "Done") not in {(s.state, s.next_state) for s in plain.samples}
    assert max(s.step for s in stay.samples) > max(s.step for s in plain.samples)


def test_a_session_names_the_seeds_it_places_episodes_from() -> None:
    plan = DemoPlan(
        "FormCol",
        "Column",
        {"Mid": 3},
        episodes=5,
        training_episodes=0,
        cover_episodes=20,
        rounds=16,
        seed=0,
    )
    assert plan.seed_stride() == 100
    assert plan.seed_span() == range(0, 1520)


def test_demonstrate_refuses_evaluation_seeds(tmp_path: Path) -> None:
    result = run_cli(
        "demonstrate",
        str(TRAINER),
        "-b",
        "FormCol",
        "-e",
        "Column",
        "--rounds",
        "3",
        "--seed",
        "6950",
        "-o",
        str(tmp_path / "x.csv"),
    )
    assert result.exit_code == 2
    assert "seeds 6950-7153, which reach the evaluation seeds" in result.stderr
    assert not (tmp_path / "x.csv").exists()
