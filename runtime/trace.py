"""Per-tick traces of a run: one row per agent per recorded tick (pose, group, active
behavior and state), as CSV or JSON Lines, written atomically."""

from __future__ import annotations

import csv
import json
import math
from typing import IO

from hitabc.core.fileio import atomic_open
from hitabc.runtime.engine import Engine

COLUMNS = [
    "tick",
    "agent",
    "controller",
    "group",
    "type",
    "x",
    "y",
    "heading_deg",
    "behavior",
    "state",
]


class TraceWriter:
    """Collects rows in a temporary file beside the target; `close()` renames it in place."""

    def __init__(self, path: str, every: int = 1) -> None:
        self.path = path
        self.every = max(1, every)
        self.jsonl = path.endswith((".jsonl", ".ndjson"))
        self._ctx = atomic_open(path, "w")
        self._fh: IO[str] = self._ctx.__enter__()
        self._csv = None if self.jsonl else csv.writer(self._fh)
        if self._csv is not None:
            self._csv.writerow(COLUMNS)

    def record(self, engine: Engine) -> None:
        if engine.tick % self.every:
            return
        w = engine.world
        behaviors, states = engine.leaf_names()
        types = engine.scenario.type_names
        for i in range(w.n):
            row = [
                engine.tick,
                i,
                int(w.controller[i]),
                int(w.group[i]),
                types[i],
                round(float(w.pos[i, 0]), 6),
                round(float(w.pos[i, 1]), 6),
                round(math.degrees(float(w.heading[i])), 4),
                behaviors[i],
                states[i],
            ]
            if self._csv is not None:
                self._csv.writerow(row)
            else:
                self._fh.write(json.dumps(dict(zip(COLUMNS, row, strict=True))) + "\n")

    def close(self, ok: bool = True) -> None:
        if ok:
            self._ctx.__exit__(None, None, None)
        else:
            err = RuntimeError("run failed")
            self._ctx.__exit__(type(err), err, None)
