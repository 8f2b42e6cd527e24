"""Formation quality relative to the goal (docs/metrics.md). The metrics live in the runtime
(hitabc.runtime.formation), where the `formation(...)` test of a scenario reads them; they are
re-exported here with the report `hitabc run` prints after a formation."""

from __future__ import annotations

from typing import Any

import numpy as np

from hitabc.runtime.formation import (
    FORMATIONS,
    FormationMetrics,
    Thresholds,
    formation_metrics,
)

__all__ = ["FORMATIONS", "FormationMetrics", "Thresholds", "formation_metrics", "formation_report"]


def formation_report(behavior: str, engine: Any) -> list[str]:
    """The lines `hitabc run` prints after a run of one of the line formations' entry behaviors
    (one team, one Head, one Tail, a goal marker): the metrics against their thresholds. Any
    other run: no lines."""
    angle = next((a for e, a in FORMATIONS.values() if e == behavior), None)
    w = engine.world
    if angle is None or len(engine.ctl_parent) != 1 or not w.markers:
        return []
    heads, tails = np.flatnonzero(w.group == 0), np.flatnonzero(w.group == 1)
    if len(heads) != 1 or len(tails) != 1:
        return []
    m = formation_metrics(
        w.pos, w.heading, int(heads[0]), int(tails[0]), next(iter(w.markers.values())), angle
    )
    t = Thresholds()
    verdict = "formed" if m.ok(t) else "not formed"
    return [
        f"formation: {verdict}",
        f"  head facing goal   {m.head_facing_deg:7.2f} deg  (<= {t.head_facing_deg})",
        f"  line straightness  {m.line_deviation:7.2f}      (<= {t.line_deviation})",
        f"  line angle error   {m.line_angle_deg:7.2f} deg  (<= {t.line_angle_deg})",
        f"  spacing CV         {m.spacing_cv:7.2f}      (<= {t.spacing_cv})",
        f"  smallest gap       {m.min_gap:7.2f}      (>= {t.min_gap})",
        f"  orientation spread {m.orientation_deg:7.2f} deg  (<= {t.orientation_deg})",
        f"  tail at the end    {'yes' if m.tail_at_end else 'no':>7}",
        f"  off the ideal line {m.ideal_deviation:7.2f}      (reported, not a criterion)",
    ]
