"""Telemetry measurement of one episode: metric values over the episode and its segments.

This is the numeric core shared by ``assess`` and ``calibrate``: the metric inputs are
prepared once, the per-step evidence of every metric is computed once over the whole
episode, and each segment's value is read from it (no re-smoothing per segment).

Before the metrics see an episode, two checks guard them against bad recordings, each
leaving a note in ``measurement.notes`` (and so in the report's warnings):

- an unusable frame rate (zero, negative, NaN) is replaced by the median step of the
  timestamps (:func:`with_usable_rate`);
- a sample beyond any physical joint range (more than one full joint range past a
  URDF limit, or ``|x| > ABSURD`` for a joint without known limits: a corrupt value or
  other units) is treated as missing, like a NaN (:func:`mask_implausible`); the
  metric input then interpolates it over time.

An episode shorter than one segment is measured as one short segment, with a note.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from dqaf_tui.analysis.metrics import MetricConfig, MetricInput, MetricValues, compute
from dqaf_tui.analysis.segments import Window, segment_windows
from dqaf_tui.episode import Episode, plausible_fps
from dqaf_tui.robots import RobotProfile

#: Magnitude beyond which a joint without known limits holds no physical position.
ABSURD = 1e6


@dataclass
class TelemetryMeasurement:
    """Everything measured from the telemetry of one episode."""

    inp: MetricInput
    windows: list[Window]
    values: MetricValues

    @property
    def episode_values(self) -> dict[str, float | None]:
        return self.values.episode

    @property
    def notes(self) -> list[str]:
        """What was wrong or unusual in the telemetry, in words (input, then metrics),
        the excluded dimensions grouped by metric and reason."""
        return compact_notes(self.values.notes)

    @property
    def measurable(self) -> bool:
        """At least one metric has a value over the episode."""
        return any(v is not None for v in self.values.episode.values())

    def segment_values(self, metric: str) -> np.ndarray:
        return self.values.windows[metric]


_EXCLUDED = re.compile(r"^(?P<metric>[a-z_]+: )?excluded (?P<dim>[^:]+): (?P<why>.+)$")


def compact_notes(notes: list[str]) -> list[str]:
    """Notes without repeats; ``[<metric>: ]excluded <dim>: <reason>`` lines become one
    line per metric and reason, ``excluded (<reason>): <dim>, <dim>, ...``."""
    out: list[str | tuple[str, str]] = []
    groups: dict[tuple[str, str], list[str]] = {}
    for note in dict.fromkeys(notes):
        m = _EXCLUDED.match(note)
        if m is None:
            out.append(note)
            continue
        key = (m["metric"] or "", m["why"])
        if key not in groups:
            groups[key] = []
            out.append(key)
        groups[key].append(m["dim"])
    return [n if isinstance(n, str) else f"{n[0]}excluded ({n[1]}): {', '.join(groups[n])}"
            for n in out]


def with_usable_rate(episode: Episode) -> Episode:
    """The episode itself when its fps is a plausible rate (``episode.plausible_fps``),
    else a copy whose fps is the median step of its timestamps, or 30 Hz when those do
    not give a plausible rate either, warned."""
    fps = episode.fps
    if plausible_fps(fps):
        return episode
    t = np.asarray(episode.t, dtype=np.float64)
    steps = np.diff(t) if t.size > 1 else np.zeros(0)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    rate = 1.0 / float(np.median(steps)) if steps.size else 30.0
    rate = rate if plausible_fps(rate) else 30.0
    warnings = [*episode.warnings,
                f"fps {fps!r} unusable: {rate:.4g} Hz from the timestamps"]
    return replace(episode, fps=rate, warnings=warnings)


@lru_cache(maxsize=32)
def _plausible_range(robot: RobotProfile) -> tuple[np.ndarray, np.ndarray]:
    """Per column: one full joint range beyond each URDF limit, else ``+-ABSURD``."""
    lower, upper = robot.limits()
    span = upper - lower
    known = np.isfinite(span) & (span > 0)
    lo = np.where(known, lower - span, -ABSURD)
    hi = np.where(known, upper + span, ABSURD)
    lo.setflags(write=False)
    hi.setflags(write=False)
    return lo, hi


def mask_implausible(episode: Episode) -> tuple[Episode, list[str]]:
    """Copy of the episode with physically impossible samples set to NaN, and notes
    naming them (the episode itself and no note when every sample is plausible)."""
    lo, hi = _plausible_range(episode.robot)
    notes: list[str] = []
    arrays: dict[str, np.ndarray] = {}
    for kind in ("command", "state"):
        arr = getattr(episode, kind)
        with np.errstate(invalid="ignore"):
            bad = np.isfinite(arr) & ((arr < lo) | (arr > hi))
        if not bad.any():
            continue
        cols = np.flatnonzero(bad.any(axis=0))
        worst = float(np.max(np.abs(arr[bad])))
        names = episode.robot.joint_names
        shown = ", ".join(names[j] for j in cols[:4]) + (" ..." if cols.size > 4 else "")
        notes.append(f"{int(bad.sum())} {kind} samples beyond any physical joint range "
                     f"(|value| up to {worst:.3g} on {shown}): treated as missing")
        fixed = np.array(arr, dtype=np.float64, copy=True)
        fixed[bad] = np.nan
        arrays[kind] = fixed
    if not arrays:
        return episode, notes
    return replace(episode, command=arrays.get("command", episode.command),
                   state=arrays.get("state", episode.state)), notes


def measure(episode: Episode, segment_seconds: float = 2.5,
            config: MetricConfig | None = None) -> TelemetryMeasurement:
    """Measure every registered metric over the episode and each segment."""
    rated = with_usable_rate(episode)
    notes = [rated.warnings[-1]] if rated is not episode else []
    ep, masked = mask_implausible(rated)
    notes += masked
    inp = MetricInput.from_episode(ep, config)
    if ep.n_frames > 0 and ep.duration < segment_seconds:
        notes.append(f"the episode lasts {ep.duration:.2f} s, less than one "
                     f"{segment_seconds:g} s segment: measured as one short segment")
    inp.notes[:0] = notes
    windows = segment_windows(ep.t, inp.fps, segment_seconds)
    values = compute(inp, [(w.start, w.stop) for w in windows])
    return TelemetryMeasurement(inp, windows, values)
