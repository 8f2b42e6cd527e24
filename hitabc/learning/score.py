"""Score a library's transition functions against demonstrations it was not trained on: for
every sample, does the state's transition function pick the next state the trainer chose?

This is the paper's test mode measured offline: a held-out demonstration session (recorded
by `hitabc demonstrate` from seeds the training demonstrations never used, or by a person)
is replayed sample by sample through the learned (or authored) transitions."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hitabc.core.errors import HitabError
from hitabc.learning.samples import Demonstrations, Sample, SampleKind, load_demos


class ScoreError(HitabError):
    default_code = "E060"


@dataclass
class StateScore:
    """The samples of one (behavior, state) and those whose next state was reproduced."""

    behavior: str
    state: str
    source: str  # trained, authored, learn (untrained: the state stays), none
    right: int = 0
    total: int = 0
    #: samples where the trainer changed state (a switch to another state), and those right
    switches: int = 0
    switches_right: int = 0
    misses: list[tuple[Sample, str]] = field(default_factory=list)  # (sample, predicted)

    @property
    def accuracy(self) -> float:
        return self.right / self.total if self.total else 1.0


@dataclass
class Score:
    states: list[StateScore]

    @property
    def right(self) -> int:
        return sum(s.right for s in self.states)

    @property
    def total(self) -> int:
        return sum(s.total for s in self.states)

    @property
    def accuracy(self) -> float:
        return self.right / self.total if self.total else 1.0

    @property
    def switches(self) -> int:
        return sum(s.switches for s in self.states)

    @property
    def switches_right(self) -> int:
        return sum(s.switches_right for s in self.states)

    def by_behavior(self) -> dict[str, tuple[int, int]]:
        out: dict[str, tuple[int, int]] = {}
        for s in self.states:
            r, t = out.get(s.behavior, (0, 0))
            out[s.behavior] = (r + s.right, t + s.total)
        return out

    def as_dict(self) -> dict[str, Any]:
        return {
            "right": self.right,
            "total": self.total,
            "accuracy": self.accuracy,
            "switches": self.switches,
            "switches_right": self.switches_right,
            "behaviors": {
                b: {"right": r, "total": t, "accuracy": r / t if t else 1.0}
                for b, (r, t) in self.by_behavior().items()
            },
            "states": [
                {
                    "behavior": s.behavior,
                    "state": s.state,
                    "source": s.source,
                    "right": s.right,
                    "total": s.total,
                    "accuracy": s.accuracy,
                    "switches": s.switches,
                    "switches_right": s.switches_right,
                    "misses": [
                        {"file": m.file, "line": m.line, "expected": m.next_state, "predicted": got}
                        for m, got in s.misses
                    ],
                }
                for s in self.states
            ],
        }


def score_library(library: Mapping[str, Any], demo_paths: Iterable[str | Path]) -> Score:
    """Replay every sample of the demonstrations through the library's transitions."""
    return score_demos(library, load_demos(demo_paths, library))


def score_demos(library: Mapping[str, Any], demos: Demonstrations) -> Score:
    from hitabc.runtime.transitions import transition_function

    out: list[StateScore] = []
    for behavior in sorted(demos.samples):
        base = library["behaviors"][behavior]
        samples = demos.samples[behavior]
        for state in sorted(demos.states(behavior)):
            rows = [s for s in samples if s.state == state]
            slot = base.get("transitions", {}).get(state)
            fn = transition_function(slot, f"behavior {behavior}, state {state}") if slot else None
            result = StateScore(behavior, state, slot.get("source", "none") if slot else "none")
            X = np.array([s.values for s in rows], dtype=np.float64).reshape(len(rows), -1)
            if fn is None:
                predicted = [state] * len(rows)
            else:
                picks = fn.next_states(X)
                predicted = [fn.labels[int(i)] if i >= 0 else state for i in picks]
            for sample, got in zip(rows, predicted, strict=True):
                result.total += 1
                switch = sample.kind is SampleKind.SWITCH and sample.next_state != state
                result.switches += switch
                if got == sample.next_state:
                    result.right += 1
                    result.switches_right += switch
                else:
                    result.misses.append((sample, got))
            out.append(result)
    if not out:
        raise ScoreError("the demonstrations hold no samples")
    return Score(out)
