"""Metrics of planned and executed trajectories (installed as ``trajbench.metrics``).

- :mod:`~trajbench.metrics.catalogue`: every stored metric's name, unit, direction, gate
  tolerance and label; :class:`MetricRow`, the row type of one value;
- :mod:`~trajbench.metrics.kinematics`: per-joint standard deviations, peaks, jerk cost, limit
  violations;
- :mod:`~trajbench.metrics.tracking`: keypoint RMSE and maximum error, RMSE against a reference;
- :mod:`~trajbench.metrics.smoothness`: SPARC and (log) dimensionless jerk;
- :mod:`~trajbench.metrics.score`: every metric of one plan as long-form rows.

Equations, units and conventions: ``docs/metrics.md``.
"""

from trajbench.metrics.catalogue import (
    CATALOGUE,
    JOINT_LABELS,
    PLAN_METRICS,
    MetricRow,
    MetricSpec,
    Tolerance,
    spec,
)
from trajbench.metrics.score import metrics_table, score
from trajbench.metrics.smoothness import (
    SparcResult,
    dimensionless_jerk,
    log_dimensionless_jerk,
    sparc,
    sparc_details,
)

__all__ = [
    "CATALOGUE",
    "JOINT_LABELS",
    "PLAN_METRICS",
    "MetricRow",
    "MetricSpec",
    "SparcResult",
    "Tolerance",
    "dimensionless_jerk",
    "log_dimensionless_jerk",
    "metrics_table",
    "score",
    "sparc",
    "sparc_details",
    "spec",
]
