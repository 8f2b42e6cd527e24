"""Recording demonstrations as `hitabc demonstrate` does: a scripted trainer spec's rules play
the human, in training mode and then testing mode with corrections (docs/demonstrations.md)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from hitabc.api.library import Library

if TYPE_CHECKING:
    from hitabc.learning.demonstrate import Demonstrator, DemoPlan
    from hitabc.runtime.program import RuntimeProgram


@dataclass(frozen=True)
class DemoSetup:
    """A demonstration session planned on a trainer library, not yet run."""

    program: RuntimeProgram
    plan: DemoPlan

    def demonstrator(self) -> Demonstrator:
        """The session: `run(progress)`, then `write_csv(path)` (hitabc.learning.demonstrate)."""
        from hitabc.learning.demonstrate import Demonstrator

        return Demonstrator(self.program, self.plan)


def demo_setup(
    trainer: Library,
    behavior: str,
    entry: str,
    agents: dict[str, int],
    scenario: str | None,
    **options: Any,
) -> DemoSetup:
    """Plan demonstrations of `behavior` in the runs of `entry` (in `scenario`'s world when
    named; RunError when the library lacks it); `options` are DemoPlan's (episodes, rounds,
    steps, seed, ...)."""
    from hitabc.learning.demonstrate import DemoPlan
    from hitabc.runtime.program import RuntimeProgram
    from hitabc.runtime.simulate import scenario_of

    program = RuntimeProgram(trainer.data)
    plan = DemoPlan(behavior, entry, agents, scenario=scenario_of(program, scenario), **options)
    return DemoSetup(program, plan)
