"""Replays: a `hitabc run --trace` file as frames the studio's page plays back."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hitabc.core.errors import UsageError
from hitabc.studio.view import _hue


class Replay:
    """A `hitabc run --trace` file as frames the page plays back (CSV or JSON Lines)."""

    def __init__(self, path: str) -> None:
        import csv
        import json

        self.path = path
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as e:
            raise UsageError(f"cannot read the trace '{path}': {e}") from e
        rows: list[dict[str, Any]] = []
        try:
            # Trace format 2 (docs/traces.md): a header line first; agents' rows only.
            if path.endswith((".jsonl", ".ndjson")):
                rows = [json.loads(line) for line in text.splitlines() if line.strip()]
                rows = [r for r in rows if "tick" in r]
            else:
                rows = list(csv.DictReader(x for x in text.splitlines() if not x.startswith("#")))
            rows = [r for r in rows if r.get("kind", "agent") == "agent"]
            self._build(rows)
        except (KeyError, ValueError, TypeError) as e:
            raise UsageError(f"{path}: not a trace of 'hitabc run --trace' ({e})") from e
        if not self.ticks:
            raise UsageError(f"{path}: the trace holds no ticks")

    def _build(self, rows: list[dict[str, Any]]) -> None:
        by_tick: dict[int, list[dict[str, Any]]] = {}
        for r in rows:
            by_tick.setdefault(int(r["tick"]), []).append(r)
        self.ticks = sorted(by_tick)
        first = sorted(by_tick[self.ticks[0]], key=lambda r: int(r["agent"])) if rows else []
        self.types = sorted({str(r["type"]) for r in first})
        self.first = first
        self.frames: list[dict[str, Any]] = []
        for t in self.ticks:
            tick_rows = sorted(by_tick[t], key=lambda r: int(r["agent"]))
            self.frames.append(
                {
                    "tick": t,
                    "x": [float(r["x"]) for r in tick_rows],
                    "y": [float(r["y"]) for r in tick_rows],
                    "h": [math.radians(float(r["heading_deg"])) for r in tick_rows],
                    "label": [f"{r['behavior']}/{r['state']}" for r in tick_rows],
                    "palette": {
                        f"{r['behavior']}/{r['state']}": _hue(str(r["state"])) for r in tick_rows
                    },
                }
            )
        xs = [v for f in self.frames for v in f["x"]] or [0.0]
        ys = [v for f in self.frames for v in f["y"]] or [0.0]
        self.extent = (min(xs), min(ys), max(xs), max(ys))

    def scene(self) -> dict[str, Any]:
        x0, y0, x1, y1 = self.extent
        pad = 5.0
        return {
            "replay": True,
            "path": self.path,
            "types": self.types,
            "type": [self.types.index(str(r["type"])) for r in self.first],
            "group": [int(r["group"]) for r in self.first],
            "controller": [int(r["controller"]) for r in self.first],
            "origin": [x0 - pad, y0 - pad],
            "width": max(x1 - x0, y1 - y0) + 2 * pad,
            "height": max(x1 - x0, y1 - y0) + 2 * pad,
            "radius": 0.5,
            "markers": {},
            "obstacles": [],
            "ticks": self.ticks,
            "mode": "replay",
            "buttons": [],
            "behaviors": [],
        }
