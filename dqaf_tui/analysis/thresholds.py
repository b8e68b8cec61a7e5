"""Thresholds in force for an assessment: the task's calibrated ones, or the defaults.

Per metric k and level (``episode``, ``segment``): ``theta_k`` and spread ``w_k``.
Calibrated values come from the task file's ``[thresholds]`` (written by
``calibrate``); a metric missing there, or no calibration at all, falls back to the
metric's robot-profile default and the report says ``uncalibrated`` (for the whole
set) or names the metrics that fell back. Floors apply to every source, so a
hand-edited zero threshold cannot turn any contact into a violation.

The calibration also fixes one metric constant: the shortest still run that is a
hesitation (``static_min_run_s``), which :meth:`ResolvedThresholds.metric_config`
hands to the metrics (default 1 s when uncalibrated).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from dqaf_tui.analysis.metrics import METRICS, MetricConfig
from dqaf_tui.report import ThresholdInfo
from dqaf_tui.task import Task

LEVELS = ("episode", "segment")


@dataclass(frozen=True)
class Level:
    theta: float
    spread: float


@dataclass
class ResolvedThresholds:
    """``values[level][metric] -> Level``, with the source and notes for the report."""

    source: Literal["calibrated", "uncalibrated", "manual"]
    values: dict[str, dict[str, Level]]
    n_experts: int = 0
    notes: list[str] = field(default_factory=list)
    min_run_s: float = MetricConfig.static_min_run_s

    def get(self, level: str, metric: str) -> Level:
        return self.values[level][metric]

    def metric_config(self) -> MetricConfig:
        """The metric constants these thresholds were calibrated with."""
        return MetricConfig(static_min_run_s=self.min_run_s)

    def report_info(self) -> ThresholdInfo:
        """These thresholds as a report states them (``Assessment.thresholds``):
        thresholds and spreads per level, rounded to 6 decimals."""
        episode, segment = self.values["episode"], self.values["segment"]
        return ThresholdInfo(
            source=self.source,
            values={n: round(lv.theta, 6) for n, lv in episode.items()},
            spreads={n: round(lv.spread, 6) for n, lv in episode.items()},
            segment_values={n: round(lv.theta, 6) for n, lv in segment.items()},
            segment_spreads={n: round(lv.spread, 6) for n, lv in segment.items()},
            n_experts=self.n_experts, notes=self.notes)


def default_spread(metric_name: str, theta: float, level: str = "segment") -> float:
    """Uncalibrated spread: ``max(floor, min(|theta| / 2, 2 floor))``.

    Half the threshold for fractions and rates, but never more than twice the floor,
    so a log-scale metric (LDLJ, threshold ~15-21) does not get a spread of several
    units, which would let almost any jerk keep a perfect subscore."""
    floor = METRICS[metric_name].spread_floor[level]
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
                theta = max(table[name].threshold, m.threshold_floor[lv])
                spread = max(table[name].spread, m.spread_floor[lv])
            else:
                theta = m.default_threshold[lv]
                spread = default_spread(name, theta, lv)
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
    notes += [f"floor used for {f}" for f in cal.floored]
    min_run = max(cal.static_min_run_s or 0.0, MetricConfig.static_min_run_s)
    return ResolvedThresholds(cal.source, values, cal.n_experts, notes, min_run)
