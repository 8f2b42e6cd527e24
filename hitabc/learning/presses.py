"""What a press of the trainer's button records: the one rule the scripted demonstrator
(`hitabc demonstrate`, where the trainer's rules press) and the studio (where a person does)
share, and the demonstration CSV they both write (docs/demonstrations.md)."""

from __future__ import annotations

import csv
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from hitabc.core.fileio import atomic_open
from hitabc.runtime.transitions import TransitionFunction

SAMPLE_COLUMNS = ["behavior", "episode", "step", "agent", "state", "next_state", "kind"]
#: decimals of a feature value in a demonstration CSV
CSV_DIGITS = 6


@dataclass
class Sample:
    episode: int
    step: int
    #: the agent's (or controller's) index; text when read back from a CSV
    agent: int | str
    state: str
    next_state: str
    kind: str
    features: list[float]


def choose(fn: TransitionFunction | None, labels: list[int], X: np.ndarray, s: int) -> np.ndarray:
    """The state (an index of the instance) a transition function picks in state s for each
    row of X; s itself where it stays, or where the state has no transitions."""
    if fn is None:
        return np.full(len(X), s, dtype=np.int64)
    choice = fn.next_states(X)
    mapping = np.asarray(labels + [s], dtype=np.int64)
    return mapping[np.where(choice >= 0, choice, len(labels))]


class SampleStore:
    """The samples of one session, in the order of their ticks, and what they hold."""

    def __init__(self) -> None:
        self.samples: list[Sample] = []
        #: (state, next state, features as written) of every sample: a correction the
        #: session already holds is not recorded again
        self.recorded: set[tuple[str, str, tuple[float, ...]]] = set()

    @staticmethod
    def key(sample: Sample) -> tuple[str, str, tuple[float, ...]]:
        """A sample as the CSV writes it: state, next state, rounded features."""
        return (
            sample.state,
            sample.next_state,
            tuple(round(v, CSV_DIGITS) for v in sample.features),
        )

    def record(self, sample: Sample, at: int | None = None) -> None:
        """Add a sample (at index `at`: default the end)."""
        self._insert(sample, len(self.samples) if at is None else at)

    def _insert(self, sample: Sample, at: int) -> None:
        self.recorded.add(self.key(sample))
        self.samples.insert(at, sample)


class PressRecorder:
    """What one press of the trainer's button records: the one rule shared by the scripted
    demonstrator (`hitabc demonstrate`, whose trainer's rules press) and the studio (where a
    person does). A press switching agent from state s to t at a tick records

    - the switch (s, features, t), unless the agent's last press was the same switch (an
      agent that sits in Done, Start -> Done every tick, is one press, not one a tick);
    - with `before`, the tick before as a continuation (s, its features, s), when the agent
      was in s on that tick (the trainer's last "not yet"; `observe` keeps those features);
    - a continuation (t, features, t) when t is meant to continue: not Done, and the rules
      of t (`rules_of`, default: the instance's own transitions; none at all: it continues)
      keep t at these features.

    A correction (testing mode) is one sample, not recorded again when the store holds it."""

    def __init__(
        self,
        store: SampleStore,
        episode: int,
        before: bool = False,
        rules_of: Callable[[Any], Any] | None = None,
    ) -> None:
        self.store = store
        self.episode = episode
        self.before = before
        self.rules_of = rules_of
        #: per agent, the last switch recorded: sitting in Done (Start -> Done each tick)
        #: is not a new action of the trainer, so a repeat is not recorded again
        self.last_switch: dict[int, tuple[str, str]] = {}
        #: (instance, state, agent) -> (tick, features) of the last tick the agent spent there
        self.previous: dict[tuple[int, int, int], tuple[int, np.ndarray]] = {}

    def sample(
        self, tick: int, agent: int, x: np.ndarray, inst: Any, s: int, t: int, kind: str
    ) -> Sample:
        return Sample(
            self.episode,
            tick,
            agent,
            inst.states[s].name,
            inst.states[t].name,
            kind,
            [float(v) for v in x],
        )

    def add(
        self,
        tick: int,
        agent: int,
        x: np.ndarray,
        inst: Any,
        s: int,
        t: int,
        kind: str,
        correction: bool = False,
        at: int | None = None,
    ) -> bool:
        """Record a sample (at index `at` of the store: default the end). A correction is
        not recorded when the store holds the same sample (state, next state and features as
        the CSV writes them): a trainer who corrects a stopped agent twice teaches nothing
        the first time did not. Returns whether it was recorded."""
        sample = self.sample(tick, agent, x, inst, s, t, kind)
        if correction and self.store.key(sample) in self.store.recorded:
            return False
        self.store.record(sample, at)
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
        """Training mode: record a sample; returns whether it was recorded."""
        return self.add(tick, agent, x, inst, s, t, kind, at=at)

    def admit(self, pair: tuple[str, str]) -> bool:
        """Whether a new switch (state, next state) is recorded at all."""
        return True

    def continues(self, inst: Any, t: int, x: np.ndarray) -> bool:
        """Whether state t is meant to continue at features x (see the class)."""
        if t == inst.done_index:
            return False
        rules = inst if self.rules_of is None else self.rules_of(inst)
        return bool(choose(rules.transitions[t], rules.label_index[t], x[None, :], t)[0] == t)

    def press(self, tick: int, agent: int, x: np.ndarray, inst: Any, s: int, t: int) -> None:
        """The trainer switches `agent`, running instance inst in state s, to state t."""
        pair = (inst.states[s].name, inst.states[t].name)
        if self.last_switch.get(agent) == pair:
            return
        self.last_switch[agent] = pair
        if not self.admit(pair):
            return
        # The switch is weighed before the tick before it (which, in the CSV, comes first):
        # a "not yet" is news to a learner only once it knows the switch. A recorded switch
        # is the last sample (what it made news again is earlier).
        shown = self.show(tick, agent, x, inst, s, t, "switch")
        last = self.previous.get((inst.id, s, agent))  # only kept with `before`
        if last is not None and last[0] == tick - 1:
            self.show(
                last[0],
                agent,
                last[1],
                inst,
                s,
                s,
                "continuation",
                at=len(self.store.samples) - 1 if shown else None,
            )
        # A continuation sample only for a state meant to continue: one the trainer's rules
        # would keep at these features (RoughTailAt's Choose, say, is left at once).
        if self.continues(inst, t, x):
            self.show(tick, agent, x, inst, t, t, "continuation")

    def observe(
        self,
        tick: int,
        idx: np.ndarray,
        X: np.ndarray,
        inst: Any,
        s: int,
        kept: np.ndarray | None = None,
    ) -> None:
        """The agents idx spent this tick in state s at features X (rows of idx); kept
        with `before` for the sample of the tick before a switch. `kept`: per row, whether
        the trainer kept the state this tick (None: every row). The tick before is the
        trainer's last "not yet" only there: an agent sitting in Done (Start -> Done each
        tick) said "done", not "stay", and leaving it later has no tick before to pair."""
        if not self.before:
            return
        for row, agent in enumerate(idx.tolist()):
            if kept is None or kept[row]:
                self.previous[(inst.id, s, agent)] = (tick, X[row].copy())
            else:
                self.previous.pop((inst.id, s, agent), None)


def csv_rows(
    behavior: str, features: list[str], samples: list[Sample]
) -> tuple[list[str], list[list[Any]]]:
    """The header and rows of a demonstration CSV of samples (docs/demonstrations.md)."""
    header = SAMPLE_COLUMNS + list(features)
    rows = [
        [
            behavior,
            s.episode,
            s.step,
            s.agent,
            s.state,
            s.next_state,
            s.kind,
            *[repr(round(v, CSV_DIGITS)) for v in s.features],
        ]
        for s in samples
    ]
    return header, rows


def write_samples(path: str, behavior: str, features: list[str], samples: list[Sample]) -> None:
    """Write one behavior's samples as a demonstration CSV, atomically."""
    header, rows = csv_rows(behavior, features, samples)
    with atomic_open(path, "w") as fh:
        w = csv.writer(fh, lineterminator="\n")
        w.writerow(header)
        w.writerows(rows)
