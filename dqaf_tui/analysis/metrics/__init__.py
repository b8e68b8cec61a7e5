"""The telemetry metrics of the DQAF paper, registered in one table.

``METRICS`` maps each name to a :class:`Metric`, in the report's order:

- ``action_saturation`` (:mod:`.saturation`): fraction of arm dimension-steps within
  2 % of a URDF bound;
- ``ldlj`` (:mod:`.smoothness`): log dimensionless jerk of the arm trajectory, larger
  = jerkier;
- ``gripper_chatter`` (:mod:`.chatter`): hand open/close transitions per second, with
  hysteresis;
- ``static_fraction`` (:mod:`.static`): fraction of steps whose arm command speed is
  below the episode's adaptive threshold.

:func:`compute` takes the cleaned input of one episode and sample windows
``[start, stop)``: each metric's per-step evidence is computed **once** over the whole
episode, then read for the episode ``[0, N)`` and for every window. Adding a metric is
one class (``steps`` and ``window``; its thresholds, floors, texts and weight, which
:func:`_checked` verifies at import) and one argument in ``METRICS``.

Undefined values are ``None`` at the episode level and NaN in the window arrays; no
metric ever returns NaN or inf as a value.

One rule joins two metrics: LDLJ is undefined in a window where the arms are still
``STILL_FOR_SMOOTHNESS`` (80 %) of the time or more (every still step counts here,
``still`` of the static fraction's evidence, and every step of the idle ends, which
have no deliberate motion by definition, even where tracking drift lifts a step's
speed over the still threshold). The jerk of a held
pose is the jerk of tracking noise (an idle real G1 arm scores about as high as
tremor), so a stall or an idle end would be reported as jerky motion; it is the static
fraction's to report. Except where the arm oscillates in place: when the median squared
jerk of the window's still steps exceeds ``TREMOR_FACTOR`` (5) times the median of the
episode's moving steps, the window is a tremor, not a held pose, and LDLJ judges it.
On the 12 real G1 pick episodes the still steps' median squared jerk is 0.3-1.9 times
that of the moving steps (tracking noise); a 5 Hz, 0.02 rad tremor on three joints of
a held arm is 30-80 times it (3e5 rad^2/s^6), and the 1 s command speed, which averages
the tremor away, calls 80-98 % of its steps still.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from dqaf_tui.analysis.metrics.chatter import Chatter
from dqaf_tui.analysis.metrics.inputs import (
    Metric,
    MetricConfig,
    MetricInput,
    MetricTexts,
    StepEvidence,
)
from dqaf_tui.analysis.metrics.saturation import Saturation
from dqaf_tui.analysis.metrics.smoothness import Ldlj
from dqaf_tui.analysis.metrics.static import StaticFraction

__all__ = ["EVIDENCE_TEXTS", "METRICS", "Metric", "MetricConfig", "MetricInput",
           "MetricTexts", "MetricValues", "StepEvidence", "compute", "texts_of"]

STILL_FOR_SMOOTHNESS = 0.8
TREMOR_FACTOR = 5.0

LEVELS = ("episode", "segment")
SHORT_MAX = 10


def _checked(*metrics: Metric) -> dict[str, Metric]:
    """The registry, each metric checked for what the rest of the program reads from it:
    a unique name and a unit, thresholds, floors and spreads for both levels (floors
    positive, defaults at or above them), its texts (a short label of at most
    ``SHORT_MAX`` characters, alert words, coaching keywords) and a positive weight.
    A metric missing any of them fails at import, not on some later screen."""
    out: dict[str, Metric] = {}
    for m in metrics:
        where = f"metric {getattr(m, 'name', m)!r}"
        if not m.name or m.name in out or not m.unit:
            raise ValueError(f"{where}: a unique name and a unit are required")
        for table in (m.default_threshold, m.threshold_floor, m.spread_floor):
            if set(table) != set(LEVELS):
                raise ValueError(f"{where}: thresholds and floors for {LEVELS}")
        if min(*m.threshold_floor.values(), *m.spread_floor.values()) <= 0 or any(
                m.default_threshold[lv] < m.threshold_floor[lv] for lv in LEVELS):
            raise ValueError(f"{where}: positive floors, defaults at or above them")
        t = m.texts
        if not (0 < len(t.short) <= SHORT_MAX and t.alert and t.keywords):
            raise ValueError(f"{where}: texts need a short label (<= {SHORT_MAX}), alert "
                             "words and coaching keywords")
        if not m.weight > 0 or m.median_margin < 0:
            raise ValueError(f"{where}: a positive weight and a median margin >= 0")
        out[m.name] = m
    return out


METRICS: dict[str, Metric] = _checked(Saturation(), Ldlj(), Chatter(), StaticFraction())

#: The words of the evidence kinds that are no telemetry metric: semantic anomalies
#: (``anomalies``, ``regressions``) and the idle ends (``metrics.idle_ends``).
EVIDENCE_TEXTS: dict[str, MetricTexts] = {
    "backtracking": MetricTexts.of("backtrack", "progress went backwards",
                                   "redo, redid, retry, undo, restart, backtrack, go back, "
                                   "going back, start over, do it over, back and forth"),
    "progress_drop": MetricTexts.of("regress", "progress went backwards",
                                    "redo, redid, retry, undo, restart, go back, going back, "
                                    "start over, lose, lost, drop, dropped"),
    "stall": MetricTexts.of("stall", "no progress for a while",
                            "stall, stuck, hesitate, halfway, think, keep moving, do not stop, "
                            "pause"),
    "incomplete": MetricTexts.of("incomplete", "the task is not finished",
                                 "finish, finished, complete, completed, every step, "
                                 "last step, halfway"),
    "unusable_recording": MetricTexts.of("recording", "the recording cannot be judged",
                                         "recorder, camera, cameras, tracking, headset, "
                                         "calibrate, calibration, record again"),
    "idle_lead_in": MetricTexts.of("lead-in", "the arms wait before starting",
                                   "begin, begins, ready, start moving, right away, "
                                   "as soon as"),
    "idle_lead_out": MetricTexts.of("lead-out", "the arms wait after the task",
                                    "to rest, at rest, rest pose, rest position, "
                                    "stop the recording, stop recording, end the recording, "
                                    "when you are done"),
}


def texts_of(kind: str) -> MetricTexts:
    """The words of an evidence kind: a metric's own, else ``EVIDENCE_TEXTS``' entry,
    else the kind's name itself (an unknown kind, e.g. from a newer report)."""
    if kind in METRICS:
        return METRICS[kind].texts
    if kind in EVIDENCE_TEXTS:
        return EVIDENCE_TEXTS[kind]
    words = kind.replace("_", " ")
    return MetricTexts(words[:SHORT_MAX], words, frozenset(words.split()))


@dataclass
class MetricValues:
    """Values of every registered metric for one episode.

    - ``episode``: name -> value over the whole episode, None when undefined;
    - ``windows``: name -> (J,) float array, one value per window, NaN when undefined;
    - ``evidence``: name -> the per-step evidence the values were read from;
    - ``notes``: the input's notes, then each metric's, prefixed with its name.
    """

    episode: dict[str, float | None]
    windows: dict[str, np.ndarray]
    evidence: dict[str, StepEvidence]
    notes: list[str] = field(default_factory=list)


def _finite(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


def compute(inp: MetricInput, windows: Sequence[tuple[int, int]]) -> MetricValues:
    """Every metric over the episode and over each window ``[start, stop)``.

    Windows are clipped to ``[0, N)``; an empty one is undefined.
    """
    n = inp.n
    bounds = [(max(0, int(a)), min(n, int(b))) for a, b in windows]
    episode: dict[str, float | None] = {}
    per_window: dict[str, np.ndarray] = {}
    evidence: dict[str, StepEvidence] = {}
    notes = list(inp.notes) + [f"excluded {e}" for e in inp.excluded]
    for name, metric in METRICS.items():
        ev = metric.steps(inp)
        evidence[name] = ev
        episode[name] = _finite(metric.window(inp, ev, 0, n)) if n else None
        vals = np.full(len(bounds), np.nan)
        for j, (a, b) in enumerate(bounds):
            v = _finite(metric.window(inp, ev, a, b)) if b > a else None
            if v is not None:
                vals[j] = v
        per_window[name] = vals
        notes += [f"{name}: {s}" for s in ev.notes]
        notes += [f"{name}: excluded {e}" for e in ev.excluded if e not in inp.excluded]
        undefined = int(np.isnan(vals).sum())
        if undefined and episode[name] is not None:
            notes.append(f"{name}: undefined in {undefined} of {len(bounds)} windows")
    _no_smoothness_when_still(bounds, per_window, episode, evidence, notes, n)
    return MetricValues(episode, per_window, evidence, notes)


def _windows(n: int) -> str:
    return f"{n} window" if n == 1 else f"{n} windows"


def _no_smoothness_when_still(bounds: Sequence[tuple[int, int]],
                              per_window: dict[str, np.ndarray],
                              episode: dict[str, float | None],
                              evidence: dict[str, StepEvidence], notes: list[str],
                              n: int) -> None:
    """LDLJ -> NaN in windows where the arms hold still (module docstring), and None
    over the episode by the same rule (the whole episode is a window too)."""
    static, ldlj = evidence["static_fraction"], evidence["ldlj"]
    if not static.scalars.get("defined") or not ldlj.scalars.get("defined"):
        return
    still, jerk = static.arrays["still"], ldlj.arrays["jerk_sq"]
    moving = jerk[~still]
    ref = float(np.median(moving if moving.size else jerk))
    held_all = still | ~static.arrays["active"]  # an idle end holds, whatever its drift
    values = per_window["ldlj"]
    hidden = tremor = 0
    for j, (a, b) in enumerate(bounds):
        if b <= a or not np.isfinite(values[j]):
            continue
        held = held_all[a:b]
        if held.mean() < STILL_FOR_SMOOTHNESS:
            continue
        if float(np.median(jerk[a:b][held])) > TREMOR_FACTOR * ref:
            tremor += 1
            continue
        values[j] = np.nan
        hidden += 1
    if episode["ldlj"] is not None and n and held_all.mean() >= STILL_FOR_SMOOTHNESS \
            and float(np.median(jerk[held_all])) <= TREMOR_FACTOR * ref:
        episode["ldlj"] = None
        notes.append(f"ldlj: not judged over the episode: the arms were still "
                     f"{STILL_FOR_SMOOTHNESS:.0%} of the time or more")
    if hidden:
        notes.append(f"ldlj: not judged in {_windows(hidden)} where the arms were "
                     f"still {STILL_FOR_SMOOTHNESS:.0%} of the time or more")
    if tremor:
        notes.append(f"ldlj: judged in {_windows(tremor)} where the arms held their place "
                     f"but oscillated (jerk over {TREMOR_FACTOR:g}x that of their motion)")
