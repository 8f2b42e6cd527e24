"""Mesa's own Boids example (mesa.examples.basic.boid_flockers, from the `bench` extra) at a
given size, as the outside baseline of benchmarks/runtime.py: agent-steps per second of
BoidFlockers.step(). The field grows with the agents (100 x 100 per 100 boids) so that the
density, and with it each boid's neighbour count, stays that of the example's default.

    .venv/bin/python benchmarks/mesa_boids.py --agents 100 --ticks 50
"""

from __future__ import annotations

import argparse
import math
import time


def measure(agents: int, ticks: int, warmup: int = 1) -> dict[str, float]:
    from mesa.examples.basic.boid_flockers.model import BoidFlockers

    side = 100.0 * math.sqrt(agents / 100.0)
    model = BoidFlockers(population_size=agents, width=side, height=side, seed=0)
    for _ in range(warmup):
        model.step()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(ticks):
        model.step()
    dt, cpu = time.perf_counter() - t0, max(time.process_time() - c0, 1e-9)
    return {
        "agents": agents,
        "ticks_per_s": ticks / dt,
        "agent_steps_per_s": agents * ticks / dt,
        "cpu_ticks_per_s": ticks / cpu,
        "cpu_agent_steps_per_s": agents * ticks / cpu,
    }


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--agents", type=int, default=100)
    ap.add_argument("--ticks", type=int, default=20)
    args = ap.parse_args()
    r = measure(args.agents, args.ticks)
    print(f"mesa agents={r['agents']} agent_steps_per_s={r['agent_steps_per_s']:.0f}")


if __name__ == "__main__":
    main()
