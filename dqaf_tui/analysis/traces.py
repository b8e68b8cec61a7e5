"""Per-step telemetry traces of one episode, for a viewer to draw under the segment rows.

The stored report holds one value per metric and segment; the operator also wants to
see *when* within a segment the arm stopped, the grip toggled, a joint ran into its
limit or the motion got jerky. :func:`step_traces` reads those series from the same
per-step evidence the metrics are computed from (``telemetry.measure``, default
``MetricConfig``), so what is drawn is what was judged:

- **arm command speed** ``v_t`` (rad/s, the static fraction's 1 s span) with the
  still threshold ``theta_static`` as a line: below it the arms count as still;
- **hand closure** ``c_t`` (0 open .. 1 closed) of the hand that moved most, with the
  chatter bands: closed above ``lo + close (hi - lo)``, open below
  ``lo + open (hi - lo)`` (the hysteresis of ``metrics/chatter.py``), in between the
  band where nothing toggles;
- **distance to the nearest joint limit** ``d_t = min_i min(a_ti - l_i, u_i - a_ti) /
  (u_i - l_i)`` over the arm joints with known limits whose command moves (a fraction
  of each joint's range: 0 at a limit, 0.5 in the middle), with the saturation margin
  ``m`` as a line: below it the joint counts as saturated;
- **jerk level** ``log10 ||x'''_t||`` (rad/s^3, the LDLJ's Savitzky-Golay jerk), on a
  log scale since it spans decades.

:func:`binned` reduces a series to one value per plot column (the widget's axis), by
the reduction that keeps what matters: the peak speed and jerk, the mean closure, the
least limit distance. Pure numpy on an :class:`Episode`: no I/O, no Textual.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dqaf_tui.analysis.metrics import MetricConfig
from dqaf_tui.analysis.metrics.saturation import CONSTANT_TOL
from dqaf_tui.analysis.telemetry import measure
from dqaf_tui.episode import Episode

REDUCE = {"max": np.fmax.reduceat, "min": np.fmin.reduceat}


@dataclass(frozen=True)
class StepTrace:
    """One per-step series on the episode's time axis.

    ``t`` (N,) seconds from the episode's first sample; ``values`` (N,), NaN where
    undefined; ``lo``..``hi`` the vertical range to draw; ``lines`` threshold levels
    (in ``values``' units); ``band`` a (low, high) range drawn as a band; ``metric``
    the metric whose evidence windows belong on this trace; ``reduce`` how
    :func:`binned` merges the steps of one column (``max``, ``min`` or ``mean``)."""

    name: str
    unit: str
    metric: str
    t: np.ndarray
    values: np.ndarray
    lo: float
    hi: float
    lines: tuple[float, ...] = ()
    band: tuple[float, float] | None = None
    reduce: str = "max"
    legend: str = ""


def _range(values: np.ndarray, floor: float, *levels: float) -> float:
    """The top of the vertical range: the 99th percentile of the finite values (a spike
    does not flatten the rest), at least ``floor`` and above every level."""
    finite = values[np.isfinite(values)]
    top = float(np.percentile(finite, 99.0)) if finite.size else floor
    return max(top, floor, *(1.25 * lv for lv in levels))


def limit_distance(cmd: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """``d_t`` of the module docstring (N,): NaN when no joint has known limits and a
    moving command."""
    known = np.isfinite(lower) & np.isfinite(upper) & (upper > lower)
    moving = np.ptp(cmd, axis=0) >= CONSTANT_TOL if cmd.shape[0] else known
    cols = known & moving
    if not cols.any():
        return np.full(cmd.shape[0], np.nan)
    lo, hi = lower[cols], upper[cols]
    with np.errstate(invalid="ignore"):
        rel = np.minimum(cmd[:, cols] - lo, hi - cmd[:, cols]) / (hi - lo)
        out = np.nanmin(np.where(np.isfinite(rel), rel, np.inf), axis=1)
    out[~np.isfinite(out)] = np.nan
    return np.asarray(out, dtype=np.float64)


def step_traces(episode: Episode, segment_seconds: float = 2.5) -> list[StepTrace]:
    """The four traces of the module docstring (a hand's only when the episode has
    hands). An episode with fewer than two samples has none."""
    meas = measure(episode, segment_seconds)
    inp, evidence = meas.inp, meas.values.evidence
    if inp.n < 2:
        return []
    cfg: MetricConfig = inp.config
    out: list[StepTrace] = []

    static = evidence["static_fraction"]
    speed = np.asarray(static.arrays["speed"], dtype=np.float64)
    theta = static.scalars.get("theta_static")
    lines = (float(theta),) if theta is not None else ()
    out.append(StepTrace("arm speed", "rad/s", "static_fraction", inp.t, speed, 0.0,
                         _range(speed, 0.05, *lines), lines, reduce="max",
                         legend=f"still < {lines[0]:.2g}" if lines else ""))

    chatter = evidence["gripper_chatter"]
    if inp.hands:
        hand = max(inp.hands, key=lambda h: float(np.ptp(inp.hands[h])))
        c = np.asarray(inp.hands[hand], dtype=np.float64)
        lo, hi = chatter.scalars.get(f"{hand}_lo"), chatter.scalars.get(f"{hand}_hi")
        band = None
        if lo is not None and hi is not None and hi - lo >= cfg.chatter_min_range:
            span = hi - lo
            band = (lo + cfg.chatter_open * span, lo + cfg.chatter_close * span)
        name = hand.replace("_", " ").replace("hand", "").strip() or hand
        out.append(StepTrace(f"{name} hand closure", "", "gripper_chatter", inp.t, c, 0.0,
                             max(1.0, float(np.nanmax(c)) if c.size else 1.0), band=band,
                             reduce="mean",
                             legend=(f"band {band[0]:.2f}-{band[1]:.2f}" if band
                                     else "never toggles")))

    dist = limit_distance(inp.arm_cmd, inp.arm_lower, inp.arm_upper)
    margin = float(cfg.saturation_margin)
    out.append(StepTrace("joint-limit margin", "", "action_saturation", inp.t,
                         dist, 0.0, 0.5, (margin,), reduce="min",
                         legend=f"at limit < {margin:.0%} range"))

    ldlj = evidence["ldlj"]
    jerk_sq = np.asarray(ldlj.arrays["jerk_sq"], dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        level = np.where(jerk_sq > 0, 0.5 * np.log10(jerk_sq), np.nan)
    if not ldlj.scalars.get("defined"):
        level = np.full(inp.n, np.nan)
    finite = level[np.isfinite(level)]
    low = float(np.percentile(finite, 1.0)) if finite.size else 0.0
    out.append(StepTrace("jerk", "log10 rad/s³", "ldlj", inp.t, level, low,
                         _range(level, low + 1.0), reduce="max",
                         legend=f"peak 1e{float(finite.max()):.1f}" if finite.size else ""))
    return out


def binned(trace: StepTrace, duration: float, width: int) -> np.ndarray:
    """One value per column of an axis of ``width`` columns over ``[0, duration]``
    (``timeline.column_of``: column ``floor(t / duration * width)``, clamped), merged by
    ``trace.reduce``; NaN for a column no step falls in."""
    out = np.full(width, np.nan)
    if width <= 0 or duration <= 0 or trace.t.size == 0:
        return out
    cols = np.clip((trace.t / duration * width).astype(np.int64), 0, width - 1)
    v = trace.values
    keep = np.isfinite(v)
    cols, v = cols[keep], v[keep]
    if cols.size == 0:
        return out
    if trace.reduce == "mean":
        sums = np.bincount(cols, weights=v, minlength=width)
        counts = np.bincount(cols, minlength=width)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = np.where(counts > 0, sums / np.maximum(counts, 1), np.nan)
        return out
    order = np.argsort(cols, kind="stable")
    cols, v = cols[order], v[order]
    starts = np.flatnonzero(np.r_[True, cols[1:] != cols[:-1]])
    out[cols[starts]] = REDUCE[trace.reduce](v, starts)
    return out
