"""One run from start to finish: set up the scenario, tick the engine, record what was asked
for. The CLI, the demonstrators and the evaluator all run through here."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hitabc.runtime.engine import Engine
from hitabc.runtime.program import RuntimeProgram
from hitabc.runtime.scenario import build_scenario
from hitabc.runtime.world import WorldParams


@dataclass
class RunResult:
    steps: int
    done: bool
    seconds: float
    agents: int
    start_pos: np.ndarray
    start_heading: np.ndarray
    engine: Engine
    #: (ticks recorded, agents, 2) positions, when a trajectory was kept
    trajectory: np.ndarray | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def agent_steps_per_s(self) -> float:
        return self.agents * self.steps / self.seconds if self.seconds > 0 else float("inf")


def simulate(
    program: RuntimeProgram,
    entry: str,
    counts: dict[str, int],
    steps: int,
    seed: int = 0,
    teams: int = 1,
    until_done: bool = True,
    keep_trajectory: bool = False,
    every: int = 1,
    on_tick: Callable[[Engine], None] | None = None,
    params: WorldParams | None = None,
    area: float | None = None,
) -> RunResult:
    """Run `entry` for at most `steps` ticks (fewer when it finishes and until_done)."""
    rng = np.random.default_rng(seed)
    scenario = build_scenario(program, entry, counts, rng, teams=teams, params=params, spacing=area)
    engine = Engine(program, scenario)
    world = scenario.world
    start_pos, start_heading = world.pos.copy(), world.heading.copy()
    frames = [world.pos.copy()] if keep_trajectory else []
    t0 = time.perf_counter()
    ran = 0
    done = False
    for k in range(steps):
        engine.step()
        ran = k + 1
        if on_tick is not None:
            on_tick(engine)
        if keep_trajectory and ran % every == 0:
            frames.append(world.pos.copy())
        if until_done and engine.top_done():
            done = True
            break
    seconds = time.perf_counter() - t0
    done = done or engine.top_done()
    trajectory = np.stack(frames) if frames else None
    return RunResult(ran, done, seconds, world.n, start_pos, start_heading, engine, trajectory)
