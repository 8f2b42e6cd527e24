"""Scripted demonstrators: a trainer's rules (authored transitions in a trainer spec) play
the human's part. First the trainer drives and a sample is recorded at every switch (plus the
continuation sample the paper describes); then, round by round, the learned transitions drive
and the trainer's rules are consulted at every tick: where they disagree, that is a correction
and one more sample, until a round needs none (the paper's train/test/correct loop). See
docs/demonstrations.md."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.core.errors import RunError
from hitabc.core.names import unknown_behavior
from hitabc.learning.learners import LearnOptions, fit_slot, options_for, reads_of
from hitabc.learning.presses import PressRecorder, SampleStore, choose
from hitabc.learning.samples import CSV_DIGITS, Sample, write_demo_csv
from hitabc.library.model import Behavior, Slot
from hitabc.library.scenario_data import Scenario
from hitabc.runtime.engine import Engine, Stacks
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.transitions import TransitionFunction, transition_function


def trainer_rules(behavior: Behavior) -> set[tuple[str, str]]:
    """The (state, next state) pairs of a behavior's authored rules that leave the state."""
    return {
        (state, rule.to)
        for state, slot in behavior.transitions.items()
        if slot.source == "authored"
        for rule in slot.rules
        if rule.to != state
    }


@dataclass
class DemoPlan:
    behavior: str
    entry: str
    counts: dict[str, int]
    episodes: int = 4
    #: episodes of the first round (training mode); None: as many as the others
    training_episodes: int | None = None
    rounds: int = 8
    steps: int = 3000
    seed: int = 0
    #: most corrections recorded per state in one episode (a trainer corrects, then watches)
    corrections_per_episode: int = 2
    #: also record, before each switch of training mode, the features of the tick before as a
    #: continuation sample (the trainer's last "not yet"), so the boundary is bracketed
    before_samples: bool = False
    #: after the training episodes, up to this many more in training mode that record only
    #: the switches of trainer rules not shown yet, until every rule has been shown
    cover_episodes: int = 0
    #: testing mode: a disagreement the learner makes good within this many ticks (it
    #: switches a tick or two late, or early and the trainer's rules follow it) is let pass;
    #: 0 corrects every tick of disagreement
    grace: int = 0
    #: training mode: record a sample only where the transitions learned from the session's
    #: samples so far would not already choose the same (the trainer does not show the
    #: learner what it already does); the switch is weighed first, then the tick before it,
    #: then the continuation
    skip_known: bool = False
    #: ticks an episode goes on after the entry is done, so that the trainer shows Done as
    #: a state to stay in (a restarted controller whose line is formed goes back to Done)
    #: and corrects a learner that leaves it; 0: the episode ends when the entry is done
    stay: int = 0
    learner: str = "tree"
    options: LearnOptions = field(default_factory=LearnOptions)
    #: the library's scenario the episodes run in (its world and placement); None: the
    #: paper's world
    scenario: Scenario | None = None

    def round_width(self) -> int:
        """The most episodes of one round (the first holds the coverage episodes too)."""
        first = self.episodes if self.training_episodes is None else self.training_episodes
        return max(first + self.cover_episodes, self.episodes)

    def seed_stride(self) -> int:
        """Round r's episodes are placed from seeds seed + r * stride + 0, 1, ...: the
        round's width rounded up to a hundred, so the seeds stay in a short range."""
        return -(-self.round_width() // 100) * 100

    def seed_span(self) -> range:
        """Every seed the session may place an episode from (docs/results.md, the seed
        protocol: they must be demonstration seeds)."""
        return range(
            self.seed, self.seed + self.seed_stride() * (self.rounds - 1) + self.round_width()
        )


@dataclass
class _Skipped:
    """A training-mode sample not recorded because the learner already got it right."""

    inst: Any
    s: int
    t: int
    sample: Sample


@dataclass
class _Pending:
    """A disagreement in testing mode, watched for the grace ticks."""

    start: int
    #: the state the trainer's rules would have the agent in now
    shadow: int
    #: the correction sample, should it come to one: (state, trainer's next state, features)
    sample: tuple[int, int, np.ndarray]
    seen: int = -1


class _DemoRecorder(PressRecorder):
    """The scripted demonstrator's presses: only rules not shown yet in the coverage
    episodes, and with skip_known only what the learner would get wrong."""

    def __init__(self, demo: Demonstrator, episode: int, only_new: bool) -> None:
        super().__init__(demo, demo.plan.behavior, episode, demo.plan.before_samples)
        self.demo = demo
        #: record only the switches of rules not shown yet (the coverage episodes)
        self.only_new = only_new

    def admit(self, pair: tuple[str, str]) -> bool:
        if self.only_new and (pair in self.demo.shown or pair not in self.demo.rules):
            return False
        self.demo.shown.add(pair)
        return True

    def show(
        self,
        tick: int,
        agent: int,
        x: np.ndarray,
        inst: Any,
        s: int,
        t: int,
        kind: str,
        at: int | None = None,
    ) -> bool:
        """Training mode: record a sample, unless (with skip_known) the learner would
        already choose t in s at these features; then it is kept aside, and recorded as soon
        as a later sample makes the learner get it wrong. Returns whether it was recorded
        now."""
        if self.demo.plan.skip_known and self.demo.predict(inst, s, x) == t:
            self.demo.skipped.setdefault(inst.states[s].name, []).append(
                _Skipped(inst, s, t, self.sample(tick, agent, x, inst, s, t, kind))
            )
            return False
        return self.add(tick, agent, x, inst, s, t, kind, at=at)


class _DemoEngine(Engine):
    """An engine whose transitions of one behavior go through the demonstrator."""

    def __init__(
        self,
        program: RuntimeProgram,
        scenario: Any,
        demo: Demonstrator,
        episode: int,
        only_new: bool = False,
    ) -> None:
        self.demo = demo
        self.episode = episode
        self.recorder = _DemoRecorder(demo, episode, only_new)
        self.corrections: dict[str, int] = {}
        #: testing mode with grace: (instance, agent) -> the disagreement being watched
        self.pending: dict[tuple[int, int], _Pending] = {}
        super().__init__(program, scenario)

    def _transit_group(
        self, stacks: Stacks, idx: np.ndarray, level: int, iid: int, s: int, is_agent: bool
    ) -> None:
        inst = self.program.instances[iid]
        if inst.behavior != self.demo.plan.behavior:
            super()._transit_group(stacks, idx, level, iid, s, is_agent)
            return
        X = self.features(stacks, inst, level, idx, is_agent)
        trainer = self._choose(inst.transitions[s], inst.label_index[s], X, s)
        label = inst.states[s].name
        learned_fn = self.demo.learned.get(label)
        applied = trainer
        if learned_fn is None:
            self._record_switches(idx, X, inst, s, trainer, iid)
        else:
            # Test mode: the learned transitions drive, and the trainer corrects them where
            # they disagree, so the corrections come from the states the learner reaches.
            learned = self._choose(learned_fn, self.demo.label_index(inst, learned_fn), X, s)
            applied = learned.copy()
            self._watch(idx, X, inst, s, iid, trainer, learned, applied)
        self.apply_next(stacks, idx, level, iid, s, applied)

    @staticmethod
    def _choose(
        fn: TransitionFunction | None, labels: list[int], X: np.ndarray, s: int
    ) -> np.ndarray:
        return choose(fn, labels, X, s)

    def _record_switches(
        self, idx: np.ndarray, X: np.ndarray, inst: Any, s: int, trainer: np.ndarray, iid: int
    ) -> None:
        for row in np.flatnonzero(trainer != s):
            self.recorder.press(self.tick, int(idx[row]), X[row], inst, s, int(trainer[row]))
        if self.demo.plan.before_samples:
            self.recorder.observe(self.tick, idx, X, inst, s, trainer == s)

    def _watch(
        self,
        idx: np.ndarray,
        X: np.ndarray,
        inst: Any,
        s: int,
        iid: int,
        trainer: np.ndarray,
        learned: np.ndarray,
        applied: np.ndarray,
    ) -> None:
        """Testing mode: the trainer follows, in its head, the state its own rules would be
        in. A disagreement starts a watch; it ends without a sample as soon as the learner
        catches up with the trainer's state. Past the grace (at once, with none), the trainer
        corrects, up to the per-state budget: the sample is the tick the disagreement began,
        and the agent takes the trainer's state. That is the trainer pressing the button: a
        state the learner never chooses is still entered and tested."""
        grace = self.demo.plan.grace
        for row, agent in enumerate(idx.tolist()):
            key = (iid, agent)
            watch = self.pending.get(key)
            if watch is not None and watch.seen != self.tick - 1:
                watch = None  # the behavior stopped and restarted in between
            if watch is None:
                if trainer[row] == learned[row]:
                    self.pending.pop(key, None)
                    continue
                watch = _Pending(
                    self.tick, int(trainer[row]), (s, int(trainer[row]), X[row].copy())
                )
                self.pending[key] = watch
            elif self._caught_up(watch, inst, X[row : row + 1], s, int(learned[row])):
                del self.pending[key]
                continue
            watch.seen = self.tick
            # Done ends the behavior (its parent moves on): the trainer cannot wait and see
            finishing = int(learned[row]) == inst.done_index != watch.shadow
            if self.tick - watch.start < grace and not finishing:
                continue
            del self.pending[key]
            if self._correct(agent, watch, inst):
                applied[row] = watch.shadow

    def _caught_up(self, watch: _Pending, inst: Any, x: np.ndarray, s: int, nxt: int) -> bool:
        """Whether the learner has caught up with a watched disagreement (x: the agent's
        features, one row; nxt: the state the learner chose); if not, the trainer's shadow
        state moves on by its rules."""
        shadow = watch.shadow
        # Done is where the trainer's rules stop: the learner has caught up when it
        # gets there too
        expected = (
            shadow
            if shadow == inst.done_index
            else int(self._choose(inst.transitions[shadow], inst.label_index[shadow], x, shadow)[0])
        )
        # Caught up: a late learner, still in the state it was in, now takes the
        # trainer's choice; or the trainer's rules move on to where an early learner
        # went. A learner that went elsewhere and came back (a state flickering each
        # tick) has not.
        s0, t0, _ = watch.sample
        if (s == s0 and nxt == t0) or (expected != shadow and nxt == expected):
            return True
        watch.shadow = expected
        return False

    def _correct(self, agent: int, watch: _Pending, inst: Any) -> bool:
        """The trainer corrects a watched disagreement, within the per-state budget: the
        sample is the tick it began. Whether the agent takes the trainer's state."""
        s0, t0, x0 = watch.sample
        label = inst.states[s0].name
        if self.corrections.get(label, 0) >= self.demo.plan.corrections_per_episode:
            return False
        kind = "switch" if t0 != s0 else "continuation"
        if self.recorder.add(watch.start, agent, x0, inst, s0, t0, kind, correction=True):
            self.corrections[label] = self.corrections.get(label, 0) + 1
        return True


class Demonstrator(SampleStore):
    """Demonstrates one behavior of a trainer library in the scenario of an entry behavior."""

    def __init__(self, program: RuntimeProgram, plan: DemoPlan) -> None:
        super().__init__()
        self.program = program
        self.plan = plan
        base = program.library.behaviors.get(plan.behavior)
        if base is None:
            raise RunError(unknown_behavior(plan.behavior, program.library.behaviors))
        if not any(s.source == "authored" for s in base.transitions.values()):
            raise RunError(
                f"the trainer spec has no rules for '{plan.behavior}': write "
                f"'transitions for {plan.behavior} {{ ... }}' to demonstrate it"
            )
        if not any(i.behavior == plan.behavior for i in program.instances):
            raise RunError(f"'{plan.behavior}' never runs under '{plan.entry}'")
        self.base = base
        self.learned: dict[str, TransitionFunction] = {}
        #: with skip_known: per state, the transitions learned from the samples so far (None:
        #: no samples, the learner stays); dropped when a sample of that state is recorded
        self.models: dict[str, TransitionFunction | None] = {}
        #: with skip_known: per state, the training-mode samples not recorded (yet)
        self.skipped: dict[str, list[_Skipped]] = {}
        self.rounds_run = 0
        #: the trainer's rules, (state, next state) pairs that leave the state
        self.rules = trainer_rules(base)
        #: the rules demonstrated so far (a switch recorded in training mode)
        self.shown: set[tuple[str, str]] = set()
        self.cover_episodes_run = 0

    def label_index(self, inst: Any, fn: TransitionFunction) -> list[int]:
        names = [st.name for st in inst.states]
        return [names.index(x) for x in fn.labels]

    def run(self, progress: Callable[[int, int], None] | None = None) -> list[Sample]:
        plan = self.plan
        first = plan.episodes if plan.training_episodes is None else plan.training_episodes
        # episode numbers never repeat across rounds
        width = plan.round_width()
        stride = plan.seed_stride()
        for rnd in range(plan.rounds):
            before = len(self.samples)
            for ep in range(first if rnd == 0 else plan.episodes):
                self._episode(rnd * width + ep, plan.seed + stride * rnd + ep)
            if rnd == 0:
                self._cover(first)
            self.rounds_run = rnd + 1
            if progress is not None:
                progress(rnd + 1, len(self.samples))
            if rnd > 0 and len(self.samples) == before:
                break
            self.learned = self._fit()
        return self.samples

    def uncovered(self) -> list[tuple[str, str]]:
        """The trainer's rules never demonstrated (no switch recorded in training mode)."""
        return sorted(self.rules - self.shown)

    def _cover(self, first: int) -> None:
        """Coverage episodes: training mode again, recording only the switches of rules not
        shown yet, until every rule has been shown or the episodes run out."""
        for ep in range(self.plan.cover_episodes):
            if not self.uncovered():
                return
            self._episode(first + ep, self.plan.seed + first + ep, only_new=True)
            self.cover_episodes_run = ep + 1

    def _episode(self, episode: int, seed: int, only_new: bool = False) -> None:
        rng = np.random.default_rng(seed)
        scenario = build_scenario(
            self.program, self.plan.entry, self.plan.counts, rng, scenario=self.plan.scenario
        )
        engine = _DemoEngine(self.program, scenario, self, episode, only_new)
        done_at: int | None = None
        for k in range(self.plan.steps):
            engine.step()
            if done_at is None and engine.top_done():
                done_at = k
            if done_at is not None and k - done_at >= self.plan.stay:
                break

    def record(self, sample: Sample, at: int | None = None) -> None:
        """Add a sample to the session (at index `at`: default the end). With skip_known,
        every sample kept aside for its state is weighed again against the transitions the
        state now learns: one they get wrong is recorded too (earliest first, in its place
        in time), until they get all of them right."""
        self._insert(sample, len(self.samples) if at is None else at)
        pending = self.skipped.get(sample.state, [])
        while pending:
            wrong = next(
                (
                    p
                    for p in pending
                    if self.predict(p.inst, p.s, np.asarray(p.sample.values)) != p.t
                ),
                None,
            )
            if wrong is None:
                return
            pending.remove(wrong)
            when = (wrong.sample.episode, wrong.sample.step)
            i = len(self.samples)
            while i > 0 and (self.samples[i - 1].episode, self.samples[i - 1].step) > when:
                i -= 1
            self._insert(wrong.sample, i)

    def _insert(self, sample: Sample, at: int) -> None:
        super()._insert(sample, at)
        self.models.pop(sample.state, None)

    def predict(self, inst: Any, s: int, x: np.ndarray) -> int:
        """The state the transitions learned from the session's samples so far choose in
        state s at features x."""
        label = inst.states[s].name
        if label not in self.models:
            self.models[label] = self._fit_state(label)
        fn = self.models[label]
        labels = [] if fn is None else self.label_index(inst, fn)
        return int(choose(fn, labels, x[None, :], s)[0])

    def _fit(self) -> dict[str, TransitionFunction]:
        out: dict[str, TransitionFunction] = {}
        for label in self.base.states:
            fn = self._fit_state(label)
            if fn is not None:
                out[label] = fn
        return out

    def _fit_state(self, label: str) -> TransitionFunction | None:
        rows = [x for x in self.samples if x.state == label]
        if not rows:
            return None
        slot = fit_slot(
            np.array([r.values for r in rows]),
            [r.next_state for r in rows],
            self.base.states,
            self.base.feature_types,
            self.plan.learner,
            options_for(self.base, self.plan.learner, self.plan.options),
            self.plan.seed,
            reads_of(self.base, label),
        )
        return transition_function(Slot.from_json(slot), f"{self.plan.behavior}.{label}")

    def write_csv(self, path: str) -> int:
        """Write the session's samples as a demonstration file (values to CSV_DIGITS
        decimals, as every recorder of presses writes them); the number of samples written."""
        write_demo_csv(path, self.program.library, self.plan.behavior, self.samples, CSV_DIGITS)
        return len(self.samples)


__all__ = [
    "CSV_DIGITS",
    "DemoPlan",
    "Demonstrator",
    "PressRecorder",
    "Sample",
    "SampleStore",
    "choose",
    "trainer_rules",
]
