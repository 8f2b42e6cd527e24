"""Formation quality relative to the goal (docs/metrics.md). The metrics live in the runtime
(hitabc.runtime.formation), where the `formation(...)` test of a scenario reads them; they are
re-exported here for the formations' evaluation and reports."""

from __future__ import annotations

from hitabc.runtime.formation import (
    FORMATIONS,
    FormationMetrics,
    Thresholds,
    formation_metrics,
)

__all__ = ["FORMATIONS", "FormationMetrics", "Thresholds", "formation_metrics"]
