"""Per-tick traces of a run (docs/traces.md): one row per agent and per virtual controller per
recorded tick, with pose, group, the state at every level of its stack and its Done flags,
as CSV or JSON Lines, written atomically. The first line names the format and its version."""

from __future__ import annotations

import csv
import json
import math
from typing import IO, Any

from hitabc.core.fileio import atomic_open
from hitabc.runtime.engine import Engine, Stacks

TRACE_FORMAT = "hitabc-trace"
TRACE_VERSION = 2

COLUMNS = [
    "tick",
    "kind",
    "agent",
    "controller",
    "group",
    "type",
    "x",
    "y",
    "heading_deg",
    "behavior",
    "state",
    "path",
    "done",
    "failed",
]


class TraceWriter:
    """Collects rows in a temporary file beside the target; `close()` renames it in place.
    Every `every`th tick is recorded, and the last tick of the run whatever its number."""

    def __init__(self, path: str, every: int = 1) -> None:
        self.path = path
        self.every = max(1, every)
        self.jsonl = path.endswith((".jsonl", ".ndjson"))
        self._ctx = atomic_open(path, "w")
        self._fh: IO[str] = self._ctx.__enter__()
        self._csv = None if self.jsonl else csv.writer(self._fh, lineterminator="\n")
        self._last = -1
        header = {"format": TRACE_FORMAT, "version": TRACE_VERSION, "columns": COLUMNS}
        if self._csv is not None:
            self._fh.write(f"# {json.dumps(header)}\n")
            self._csv.writerow(COLUMNS)
        else:
            self._fh.write(json.dumps(header) + "\n")

    def record(self, engine: Engine, force: bool = False) -> None:
        if engine.tick == self._last or (engine.tick % self.every and not force):
            return
        self._last = engine.tick
        for row in trace_rows(engine):
            if self._csv is not None:
                self._csv.writerow(row)
            else:
                self._fh.write(json.dumps(dict(zip(COLUMNS, row, strict=True))) + "\n")

    def close(self, ok: bool = True, engine: Engine | None = None) -> None:
        if ok:
            if engine is not None:
                self.record(engine, force=True)  # the final tick, whatever --trace-every
            self._ctx.__exit__(None, None, None)
        else:
            err = RuntimeError("run failed")
            self._ctx.__exit__(type(err), err, None)


def _path(engine: Engine, stacks: Stacks, i: int) -> tuple[str, str, str]:
    """(leaf behavior, leaf state, every level as 'Behavior/State' joined by ' > ')."""
    d = int(stacks.depth[i])
    if d == 0:
        return ("Done" if stacks.done[i, 0] else "-"), "-", ""
    levels = []
    for level in range(d):
        inst = engine.program.instances[int(stacks.inst[i, level])]
        levels.append(f"{inst.name}/{inst.states[int(stacks.state[i, level])].name}")
    leaf = engine.program.instances[int(stacks.inst[i, d - 1])]
    return leaf.name, leaf.states[int(stacks.state[i, d - 1])].name, " > ".join(levels)


def trace_rows(engine: Engine) -> list[list[Any]]:
    """The rows of one tick: every agent, then every virtual controller (no pose)."""
    w = engine.world
    types = engine.scenario.type_names
    rows: list[list[Any]] = []
    for i in range(w.n):
        behavior, state, path = _path(engine, engine.agents, i)
        rows.append(
            [
                engine.tick,
                "agent",
                i,
                int(w.controller[i]),
                int(w.group[i]),
                types[i],
                round(float(w.pos[i, 0]), 6),
                round(float(w.pos[i, 1]), 6),
                round(math.degrees(float(w.heading[i])), 4),
                behavior,
                state,
                path,
                int(engine.agents.done[i, 0]),
                0,
            ]
        )
    h = engine.scenario.hierarchy
    for c in range(h.n):
        behavior, state, path = _path(engine, engine.ctls, c)
        rows.append(
            [
                engine.tick,
                "controller",
                c,
                int(h.ctl_parent[c]),
                int(h.ctl_group[c]),
                h.ctl_type[c],
                "",
                "",
                "",
                behavior,
                state,
                path,
                int(engine.ctls.done[c, 0]),
                0,
            ]
        )
    return rows
