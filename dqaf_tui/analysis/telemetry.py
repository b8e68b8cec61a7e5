"""Telemetry measurement of one episode: metric values over the episode and its segments.

This is the numeric core shared by ``assess`` and ``calibrate``: the metric inputs are
prepared once, the per-step evidence of every metric is computed once over the whole
episode, and each segment's value is read from it (no re-smoothing per segment).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dqaf_tui.analysis.metrics import METRICS, MetricConfig, MetricInput, MetricValues, compute
from dqaf_tui.analysis.segments import Window, segment_windows
from dqaf_tui.episode import Episode


@dataclass
class TelemetryMeasurement:
    """Everything measured from the telemetry of one episode."""

    inp: MetricInput
    windows: list[Window]
    values: MetricValues

    @property
    def episode_values(self) -> dict[str, float | None]:
        return self.values.episode

    def segment_values(self, metric: str) -> np.ndarray:
        return self.values.windows[metric]


def measure(episode: Episode, segment_seconds: float = 2.5,
            config: MetricConfig | None = None) -> TelemetryMeasurement:
    """Measure every registered metric over the episode and each segment."""
    inp = MetricInput.from_episode(episode, config)
    windows = segment_windows(episode.t, episode.fps, segment_seconds)
    values = compute(inp, [(w.start, w.stop) for w in windows])
    return TelemetryMeasurement(inp, windows, values)


def metric_names() -> list[str]:
    return list(METRICS)
