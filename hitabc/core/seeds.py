"""The seed protocol (docs/results.md#the-seed-protocol): the random placements that
demonstrations are recorded on, those that behaviors and drills are tuned on, and those that
results are reported on are disjoint ranges, so that no reported run was seen while building."""

from __future__ import annotations

#: demonstrations (the shipped sessions start at 0, the held-out ones at 4000)
DEMONSTRATION = range(0, 5000)
#: development: tuning and checks while building
DEVELOPMENT = range(5000, 7000)
#: evaluation: 7000 and up, never used while building
EVALUATION_START = 7000


def seed_range(seed: int) -> str:
    """'demonstration', 'development' or 'evaluation' (a negative seed: 'demonstration')."""
    if seed >= EVALUATION_START:
        return "evaluation"
    if seed in DEVELOPMENT:
        return "development"
    return "demonstration"


def describe() -> str:
    """The protocol in one line, for messages."""
    return (
        f"demonstration seeds {DEMONSTRATION.start}-{DEMONSTRATION.stop - 1}, development "
        f"{DEVELOPMENT.start}-{DEVELOPMENT.stop - 1}, evaluation {EVALUATION_START} and up"
    )
