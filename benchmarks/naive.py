"""The baseline a competent user would write without hitabc: BenchSpread's motion as a plain
per-agent Python loop over a scipy k-d tree, the honest comparison for benchmarks/runtime.py.

Every tick: one cKDTree of the positions, asked once for every agent's two nearest others;
then each agent in turn, in Python, steers toward their midpoint (turn clipped
to the turn rate, full speed once roughly facing it, stopping within the midpoint
tolerance), and moves; then every touching pair (query_pairs) is pushed apart half each,
and agents are kept in the field. The same physics constants as the runtime's WorldParams,
no hierarchy, no transition functions: less work per agent than hitabc's tick, which also
runs the Line controller's features and transitions.

    .venv/bin/python benchmarks/naive.py --agents 1000 --ticks 20
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.spatial import cKDTree

SPEED = 0.5
TURN_RATE = math.radians(15.0)
RADIUS = 0.5
TOLERANCE = 0.002
FACING = math.radians(45.0)


class NaiveSpread:
    """Agents as Python lists of floats, stepped one at a time."""

    def __init__(self, agents: int, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.side = max(100.0, 3.0 * math.sqrt(agents * 16.0))
        start = rng.uniform(self.side / 3, 2 * self.side / 3, size=(agents, 2))
        self.x = start[:, 0].tolist()
        self.y = start[:, 1].tolist()
        self.h = rng.uniform(-math.pi, math.pi, size=agents).tolist()

    def step(self) -> None:
        n = len(self.x)
        pos = np.column_stack((self.x, self.y))
        tree = cKDTree(pos)
        new_x, new_y, new_h = list(self.x), list(self.y), list(self.h)
        _, near = tree.query(pos, k=3)  # one query for all, as a competent user writes it
        near = near.tolist()
        for i in range(n):
            a, b = near[i][1], near[i][2]
            gx = (self.x[a] + self.x[b]) / 2.0 - self.x[i]
            gy = (self.y[a] + self.y[b]) / 2.0 - self.y[i]
            dist = math.hypot(gx, gy)
            if dist <= TOLERANCE:
                continue
            err = (math.atan2(gy, gx) - self.h[i] + math.pi) % (2 * math.pi) - math.pi
            turn = max(-TURN_RATE, min(TURN_RATE, err))
            heading = self.h[i] + turn
            speed = min(SPEED, dist) if abs(err - turn) < FACING else 0.0
            new_h[i] = heading
            new_x[i] = self.x[i] + speed * math.cos(heading)
            new_y[i] = self.y[i] + speed * math.sin(heading)
        self.x, self.y, self.h = new_x, new_y, new_h
        self._separate()

    def _separate(self) -> None:
        pos = np.column_stack((self.x, self.y))
        for i, j in cKDTree(pos).query_pairs(2.0 * RADIUS):
            dx, dy = self.x[j] - self.x[i], self.y[j] - self.y[i]
            d = math.hypot(dx, dy) or 1.0
            push = (2.0 * RADIUS - d) / (2.0 * d)
            self.x[i] -= dx * push
            self.y[i] -= dy * push
            self.x[j] += dx * push
            self.y[j] += dy * push
        lo, hi = RADIUS, self.side - RADIUS
        self.x = [min(hi, max(lo, v)) for v in self.x]
        self.y = [min(hi, max(lo, v)) for v in self.y]


def measure(agents: int, ticks: int, warmup: int = 2) -> dict[str, float]:
    model = NaiveSpread(agents)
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
    ap.add_argument("--agents", type=int, default=1000)
    ap.add_argument("--ticks", type=int, default=20)
    args = ap.parse_args()
    r = measure(args.agents, args.ticks)
    print(f"naive agents={r['agents']} agent_steps_per_s={r['agent_steps_per_s']:.0f}")


if __name__ == "__main__":
    main()
