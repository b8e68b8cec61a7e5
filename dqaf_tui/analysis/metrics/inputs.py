"""What every telemetry metric consumes and produces.

- :class:`MetricConfig`: the tunable constants of the four metrics, with their defaults.
- :class:`MetricInput`: the arrays of one episode, cleaned once for all metrics.
- :class:`StepEvidence`: a metric's per-step evidence, computed once per episode.
- :class:`Metric`: the protocol a registered metric implements.
- :class:`MetricTexts`: the words every screen and writer uses for one kind of
  evidence (a metric's own, or a semantic kind's).

Cleaning done by :meth:`MetricInput.from_episode` (each step leaves a note):

- time ``t`` starts at 0; ``dt = 1 / fps`` (or the median step of ``t`` when the fps is
  unusable). Dropped frames leave gaps in ``t``; the derivative filters assume uniform
  spacing, so a gap is noted, not resampled (sample indices must stay those of the
  episode, because segment windows are given as sample indices).
- NaN and inf samples are replaced per dimension by linear interpolation over ``t``
  between the nearest finite samples (constant extension at the ends).
- an arm dimension whose command has no finite sample is dropped (listed in
  ``excluded``); a measured-state column without any finite sample is replaced by the
  command of that dimension.
- hand closures (0 open .. 1 closed) come from the **command** through the robot
  profile's hand model; a hand without any finite closure sample is left out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, Protocol

import numpy as np

from dqaf_tui.analysis.metrics.idle_ends import closure_ranges
from dqaf_tui.episode import Episode, plausible_fps
from dqaf_tui.robots import ARMS, BodyPart

LdljSource = Literal["command", "state"]


@dataclass(frozen=True)
class MetricConfig:
    """Constants of the four metrics (units: rad, rad/s, s, Hz, closure fraction).

    - ``saturation_margin``: ``delta_i = margin * (upper_i - lower_i)``; a command within
      ``delta_i`` of a URDF bound is saturated (method.md: 2 % of the range).
    - ``chatter_close`` / ``chatter_open``: hysteresis bands as fractions of the hand's
      closure range ``[lo, hi]``: closed above ``lo + close (hi - lo)``, open below
      ``lo + open (hi - lo)``.
    - ``chatter_min_range``: a hand whose closure range is narrower than this never
      toggles (it did not move; its noise is not chatter).
    - ``static_fraction_of_p95`` (k) and ``static_floor``:
      ``theta_static = max(floor, k * P95(speed))`` with the speed in rad/s as the norm
      over the arm dimensions. The defaults (0.10, 0.05 rad/s) were chosen on the 12
      real G1 pick episodes, into which a 6 s stall was injected whose drift is that
      of the real idle left arm: the stall scores 0.84 (mean; min 0.44) against 0.09
      for the clean episodes, where k = 0.05 and a 0.02 floor gave 0.18 against 0.01,
      and the plain step difference with those constants 0.006 against 0.002.
    - ``static_window_s``: span of the local linear fit that measures the command
      speed for the static fraction. Tracking drift wanders back and forth; over 1 s
      it nearly cancels while deliberate motion does not.
    - ``static_fast_window_s`` and ``static_fast_factor``: a step is static only if
      its speed over this short span is also below ``factor * theta_static``, so fast
      back-and-forth motion, which the 1 s fit averages away, is not a stall.
    - ``static_min_run_s``: inside the active part, a still run is a hesitation only
      when it lasts at least this long (s); shorter pauses (a grasp settling) are
      normal. ``calibrate`` sets it from the experts' longest still runs, never below
      1 s.
    - ``smoothing_cutoff_hz``: the LDLJ's Savitzky-Golay window is the shortest whose
      smoothing response is 3 dB down at ``min(smoothing_cutoff_hz, 0.4 fs)``.
    - ``ldlj_source``: ``command`` (what the operator produced; the measured state is
      filtered by the robot's own controller) or ``state`` (the measured joints).
    - ``ldlj_min_peak_speed``: a window whose peak arm speed is below this (rad/s) has
      no motion to judge, so its LDLJ is undefined.
    - ``hand_range``: calibrated closure range per hand (``left_hand``, ``right_hand``);
      without it each hand's range is the observed P1..P99 of its closure.
    """

    saturation_margin: float = 0.02
    chatter_close: float = 0.6
    chatter_open: float = 0.4
    chatter_min_range: float = 0.05
    static_fraction_of_p95: float = 0.10
    static_floor: float = 0.05
    static_window_s: float = 1.0
    static_fast_window_s: float = 0.2
    static_fast_factor: float = 4.0
    static_min_run_s: float = 1.0
    smoothing_cutoff_hz: float = 10.0
    ldlj_source: LdljSource = "command"
    ldlj_min_peak_speed: float = 0.05
    hand_range: dict[str, tuple[float, float]] | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.saturation_margin < 0.5:
            raise ValueError("saturation_margin must be in [0, 0.5)")
        if not 0.0 <= self.chatter_open < self.chatter_close <= 1.0:
            raise ValueError("chatter bands need 0 <= chatter_open < chatter_close <= 1")
        if min(self.static_window_s, self.static_fast_window_s, self.static_fast_factor,
               self.smoothing_cutoff_hz, self.static_min_run_s) <= 0:
            raise ValueError("window spans, static_fast_factor, smoothing_cutoff_hz and "
                             "static_min_run_s must be positive")
        if self.ldlj_source not in ("command", "state"):
            raise ValueError("ldlj_source must be 'command' or 'state'")


@dataclass(frozen=True)
class MetricInput:
    """Cleaned arrays of one episode; ``A`` arm dimensions, ``N`` samples."""

    t: np.ndarray
    fps: float
    dt: float
    arm_cmd: np.ndarray
    arm_state: np.ndarray
    arm_lower: np.ndarray
    arm_upper: np.ndarray
    arm_names: tuple[str, ...]
    hands: dict[str, np.ndarray]
    config: MetricConfig
    notes: list[str] = field(default_factory=list)
    excluded: list[str] = field(default_factory=list)
    _ranges: dict[str, tuple[float, float]] = field(default_factory=dict, init=False,
                                                     repr=False, compare=False)

    @property
    def n(self) -> int:
        return len(self.t)

    def closure_ranges(self) -> dict[str, tuple[float, float]]:
        """``(P1, P99)`` of each hand's closure (``idle_ends.closure_ranges``), computed
        once for the metrics that read it (chatter, the static fraction's idle ends)."""
        if self.hands and not self._ranges:
            self._ranges.update(closure_ranges(self.hands))
        return self._ranges

    def duration(self, start: int, stop: int) -> float:
        """Seconds covered by samples ``[start, stop)``: ``t[stop-1] - t[start] + dt``."""
        if stop <= start:
            return 0.0
        return float(self.t[stop - 1] - self.t[start] + self.dt)

    @classmethod
    def from_episode(cls, ep: Episode, config: MetricConfig | None = None) -> MetricInput:
        """Clean the episode's arm and hand arrays (see the module docstring)."""
        config = config or MetricConfig()
        notes: list[str] = []
        excluded: list[str] = []
        t = np.asarray(ep.t, dtype=np.float64).reshape(-1)
        t = t - t[0] if t.size else t
        fps, dt = _rate(ep.fps, t, notes)
        if t.size > 1:
            steps = np.diff(t)
            gaps = int(np.count_nonzero(steps > 1.5 * dt))
            if gaps:
                notes.append(f"{gaps} time gaps (dropped frames): derivatives assume "
                             "uniform spacing")

        lower_all, upper_all = ep.robot.limits()
        cols = ep.robot.columns(ARMS)
        all_names = ep.robot.joint_names
        names = [all_names[c] for c in cols]
        cmd = _clean(ep.command[:, cols], t, names, "command", notes)
        state = _clean(ep.state[:, cols], t, names, "state", notes)
        keep = np.isfinite(cmd).all(axis=0) if cmd.shape[0] else np.ones(len(cols), bool)
        for j in np.flatnonzero(~keep):
            excluded.append(f"{names[j]}: no finite command sample")
        missing_state = ~np.isfinite(state).all(axis=0) & keep
        if cmd.shape[0] and missing_state.any():
            state[:, missing_state] = cmd[:, missing_state]
            notes.append("measured state missing for " + ", ".join(
                names[j] for j in np.flatnonzero(missing_state)) + ": command used instead")

        hands: dict[str, np.ndarray] = {}
        for part in ep.hands():
            key = str(part.value)
            c = _closure(ep, part, t, notes)
            if c.size and np.isfinite(c).all():
                hands[key] = c
            elif c.size:
                notes.append(f"{key}: no finite closure sample, left out")
        if t.size < 2:
            notes.append(f"episode has {t.size} sample(s): metrics are undefined")
        return cls(t=t, fps=fps, dt=dt, arm_cmd=cmd[:, keep], arm_state=state[:, keep],
                   arm_lower=lower_all[cols][keep], arm_upper=upper_all[cols][keep],
                   arm_names=tuple(n for n, k in zip(names, keep, strict=True) if k),
                   hands=hands, config=config, notes=notes, excluded=excluded)


@dataclass(frozen=True)
class MetricTexts:
    """The words for one kind of evidence, in one place.

    - ``short``: its label in the metric rows and the evidence table (at most 10
      characters);
    - ``alert``: what a live alert says while recording ("the arms stopped moving");
    - ``keywords``: the words, or phrases of words, that pick the task's coaching
      sentence for its feedback. Each must say this kind of fault on its own: a word
      that many sentences use for something else ("back", "again", "over") would pick
      a sentence about another fault, so such a word only counts inside a phrase
      ("go back", "start over").
    """

    short: str
    alert: str
    keywords: frozenset[str]

    @classmethod
    def of(cls, short: str, alert: str, keywords: str) -> MetricTexts:
        """``keywords``: comma-separated words or phrases, in lower case."""
        return cls(short, alert, frozenset(" ".join(k.split()) for k in keywords.split(",")
                                           if k.strip()))


@dataclass
class StepEvidence:
    """Per-step evidence of one metric over the whole episode.

    ``arrays`` hold (N,) arrays (see each metric for its keys); ``scalars`` the
    episode-wide constants the metric derived (thresholds, window lengths, ranges), so
    every value can be traced; ``excluded`` the dimensions left out and why.
    """

    metric: str
    arrays: dict[str, np.ndarray]
    excluded: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    scalars: dict[str, float] = field(default_factory=dict)


class Metric(Protocol):
    """A telemetry metric: per-step evidence once, then values over sample windows."""

    name: str
    unit: str

    # The tables are read-only members (properties), so that a metric may hold any
    # Mapping: the metrics hold MappingProxyType tables, which a settable Mapping
    # member would refuse (a mutable member's type is invariant).
    @property
    def default_threshold(self) -> Mapping[str, float]: ...

    #: per level (``episode``, ``segment``): the lowest threshold and spread that
    #: carry physical meaning (used when the experts' values say nothing, and as a
    #: bound on hand edits)
    @property
    def threshold_floor(self) -> Mapping[str, float]: ...

    @property
    def spread_floor(self) -> Mapping[str, float]: ...

    #: a calibrated threshold lies at least this far above the experts' median (0:
    #: no such bound): differences smaller than it are not a change in quality
    median_margin: float
    #: its words (``MetricTexts``) and its weight in the quality score
    texts: MetricTexts
    weight: float

    def steps(self, inp: MetricInput) -> StepEvidence:
        """Per-step evidence over the whole episode."""
        ...

    def window(self, inp: MetricInput, ev: StepEvidence, start: int, stop: int
               ) -> float | None:
        """Value over samples ``[start, stop)``; None when undefined there."""
        ...


def _rate(fps: float, t: np.ndarray, notes: list[str]) -> tuple[float, float]:
    """``(fps, dt)``: the episode's fps if plausible, else the median step of ``t`` (if
    that is a plausible rate; else 30 Hz)."""
    if plausible_fps(fps):
        return float(fps), 1.0 / float(fps)
    steps = np.diff(t) if t.size > 1 else np.zeros(0)
    steps = steps[np.isfinite(steps) & (steps > 0)]
    dt = float(np.median(steps)) if steps.size else 1.0 / 30.0
    dt = dt if plausible_fps(1.0 / dt) else 1.0 / 30.0
    notes.append(f"fps {fps!r} unusable: {1.0 / dt:.3g} Hz from the timestamps")
    return 1.0 / dt, dt


def _closure(ep: Episode, part: BodyPart, t: np.ndarray, notes: list[str]) -> np.ndarray:
    """Command closure (N,) of one hand, as ``Episode.hand_closure`` but with non-finite
    joint values made NaN first (an inf must not read as a closed hand), then the
    closure interpolated over time."""
    q = np.array(ep.part(part, "command"), dtype=np.float64, copy=True)
    q[~np.isfinite(q)] = np.nan
    model = ep.robot.hand_models.get(part)
    with np.errstate(invalid="ignore"):
        c = model.closure(q) if model is not None else q.mean(axis=1)
    return _clean(c[:, None], t, [str(part.value)], "closure", notes)[:, 0]


def _clean(x: np.ndarray, t: np.ndarray, names: list[str], what: str,
           notes: list[str]) -> np.ndarray:
    """Copy of ``x`` (N, k) with non-finite samples interpolated over ``t`` per column.

    Columns without any finite sample stay NaN (the caller drops or replaces them).
    """
    x = np.array(x, dtype=np.float64, copy=True)
    bad = ~np.isfinite(x)
    if not bad.any():
        return x
    x[bad] = np.nan
    fixed = 0
    for j in np.flatnonzero(bad.any(axis=0)):
        ok = ~bad[:, j]
        if ok.any():
            x[bad[:, j], j] = np.interp(t[bad[:, j]], t[ok], x[ok, j])
            fixed += int(bad[:, j].sum())
    if fixed:
        cols = [names[j] for j in np.flatnonzero(bad.any(axis=0) & ~bad.all(axis=0))]
        notes.append(f"{fixed} NaN/inf {what} samples interpolated ({', '.join(cols)})")
    return x
