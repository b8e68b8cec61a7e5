"""Thresholds in force for an assessment: the task's calibrated ones, or the defaults.

Per metric k and level (``episode``, ``segment``): ``theta_k`` and spread ``w_k``.
Calibrated values come from the task file's ``[thresholds]`` (written by
``calibrate``); a metric missing there, or no calibration at all, falls back to the
metric's robot-profile default and the report says ``uncalibrated`` (for the whole
set) or names the metrics that fell back. Floors apply to every source, so a
hand-edited zero threshold cannot turn any contact into a violation.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.task import Task

LEVELS = ("episode", "segment")


@dataclass(frozen=True)
class Level:
    theta: float
    spread: float


@dataclass
class ResolvedThresholds:
    """``values[level][metric] -> Level``, with the source and notes for the report."""

    source: str
    values: dict[str, dict[str, Level]]
    n_experts: int = 0
    notes: list[str] = field(default_factory=list)

    def get(self, level: str, metric: str) -> Level:
        return self.values[level][metric]


def default_spread(metric_name: str, theta: float) -> float:
    """Uncalibrated spread: ``max(floor, min(|theta| / 2, 2 floor))``.

    Half the threshold for fractions and rates, but never more than twice the floor,
    so a log-scale metric (LDLJ, threshold ~15-21) does not get a spread of several
    units, which would let almost any jerk keep a perfect subscore."""
    floor = METRICS[metric_name].spread_floor
    return max(floor, min(0.5 * abs(theta), 2.0 * floor))


def resolve(task: Task | None) -> ResolvedThresholds:
    """The thresholds an assessment of ``task`` uses (see module docstring)."""
    cal = task.thresholds if task is not None else None
    values: dict[str, dict[str, Level]] = {lv: {} for lv in LEVELS}
    fell_back: list[str] = []
    for name, m in METRICS.items():
        for lv in LEVELS:
            table = (cal.episode if lv == "episode" else cal.segment) if cal else {}
            if name in table:
                theta = max(table[name].threshold, m.threshold_floor)
                spread = max(table[name].spread, m.spread_floor)
            else:
                theta = m.default_threshold[lv]
                spread = default_spread(name, theta)
                if cal is not None and f"{name}" not in fell_back:
                    fell_back.append(name)
            values[lv][name] = Level(float(theta), float(spread))
    if cal is None:
        return ResolvedThresholds("uncalibrated", values,
                                  notes=["no calibration: robot-profile default thresholds"])
    notes = [f"calibrated from {cal.n_experts} expert episodes at P{cal.percentile:g}"
             + (f" (version {cal.version})" if cal.version else "")]
    if fell_back:
        notes.append("defaults used for uncalibrated metrics: " + ", ".join(fell_back))
    if 0 < cal.n_experts < 5:
        notes.append(f"only {cal.n_experts} expert episodes: thresholds are rough (5+ advised)")
    return ResolvedThresholds(cal.source, values, cal.n_experts, notes)
