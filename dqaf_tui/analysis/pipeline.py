"""The one assessment entry point: ``assess(episode, task, backends) -> Assessment``
(and ``assess_many``, the same for several episodes of one task, faster).

Order of work (``method.md``):

1. telemetry: metric values over the episode and its segments (``telemetry.measure``);
2. per-segment statuses against the segment thresholds, runs and the R3 rule;
3. the semantic trace from the semantic backend at update times (when one is set),
   refined at the end by the final pose (``completion.settle``);
4. trace-derived anomalies (backtracking, progress drops, stalls, incomplete plan),
   fused with the retraces found in the arm trajectory itself (``regressions``);
5. evidence: telemetry runs and anomalies aligned to the nearest update, numbered;
6. subscores, telemetry-only and joint score, error counts, verdict;
7. feedback from the feedback writer, validated;
8. provenance: version, thresholds' source, backends, timings.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TypeVar

from dqaf_tui import __version__
from dqaf_tui.analysis import evidence as ev
from dqaf_tui.analysis import score as sc
from dqaf_tui.analysis.anomalies import Motion, trace_anomalies
from dqaf_tui.analysis.backends import (
    BatchTracing,
    EndState,
    EndStates,
    FeedbackWriter,
    SemanticBackend,
    Wrapping,
    log_of,
    served_by,
    update_times,
)
from dqaf_tui.analysis.completion import settle
from dqaf_tui.analysis.feedback import TemplateFeedback
from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.metrics.saturation import joints_at_limits
from dqaf_tui.analysis.regressions import fuse as fuse_regressions
from dqaf_tui.analysis.retrace import Retrace, find_retraces
from dqaf_tui.analysis.segments import runs, statuses
from dqaf_tui.analysis.telemetry import TelemetryMeasurement, measure, with_usable_rate
from dqaf_tui.analysis.thresholds import ResolvedThresholds, resolve
from dqaf_tui.episode import Episode
from dqaf_tui.errors import IncompatibleEpisodeError
from dqaf_tui.report import (
    Assessment,
    EpisodeInfo,
    ErrorCounts,
    Evidence,
    Provenance,
    Quality,
    Segment,
    SemanticUpdate,
    Status,
    Trim,
)
from dqaf_tui.task import Task

T = TypeVar("T")


@dataclass
class Backends:
    """The stages chosen at start-up. ``semantic`` is None when the task has no
    reference and no VLM is available: the assessment is then telemetry-only."""

    semantic: SemanticBackend | None = None
    feedback: FeedbackWriter = field(default_factory=TemplateFeedback)
    kinematic: SemanticBackend | None = None   # cross-check trace next to a VLM trace
    notes: list[str] = field(default_factory=list)


@dataclass
class Context:
    """Who and what the assessment is for (goes into the report)."""

    operator: str | None = None
    task_source: str = "defaults"


def _timed(timings: dict[str, float], key: str, fn: Callable[[], T]) -> T:
    t0 = time.perf_counter()
    out = fn()
    timings[key] = round((time.perf_counter() - t0) * 1000.0, 3)
    return out


def _segments(meas: TelemetryMeasurement, th: ResolvedThresholds, nu: float
              ) -> tuple[list[Segment], list[Evidence]]:
    status_by_metric: dict[str, list[Status]] = {}
    items: list[Evidence] = []
    theta_seg: dict[str, float] = {}
    for name in METRICS:
        lv = th.get("segment", name)
        theta_seg[name] = lv.theta
        vals = meas.segment_values(name)
        st = statuses(vals, lv.theta, nu)
        status_by_metric[name] = st
        found = ev.from_runs(runs(name, vals, st, lv.theta, lv.spread), meas.windows,
                             theta_seg)
        if name == "action_saturation":
            found = [ev.with_joints(e, joints_at_limits(
                meas.inp, [(meas.windows[k].start, meas.windows[k].stop)
                           for k in e.segments])) for e in found]
        items += found
    segments = []
    for w in meas.windows:
        segments.append(Segment(
            index=w.index, t_start=round(w.t_start, 3), t_end=round(w.t_end, 3),
            metrics={n: _num(meas.segment_values(n)[w.index]) for n in METRICS},
            status={n: status_by_metric[n][w.index] for n in METRICS}))
    return segments, items


def _end_state(backends: Backends, episode: Episode) -> EndState | None:
    """The episode's final pose against the references', from the kinematic backend
    (the cross-check next to a VLM, or the semantic backend itself; a cache around it
    is looked through); None without one."""
    for b in (backends.kinematic, backends.semantic):
        b = b.inner if isinstance(b, Wrapping) else b
        if isinstance(b, EndStates):
            return b.end_state(episode)
    return None


def _retraces(meas: TelemetryMeasurement) -> list[Retrace]:
    """Retraces in the arm command (``retrace.find_retraces``)."""
    inp = meas.inp
    if inp.n < 2 or inp.arm_cmd.shape[1] == 0:
        return []
    return find_retraces(inp.t, inp.arm_cmd)


#: A take shorter than this (s) cannot be judged: no metric has a window to work on
#: (the static fraction's speed window is 1 s) and no plan step can be done in it.
MIN_JUDGEABLE_S = 1.0


def _unusable(episode: Episode, meas: TelemetryMeasurement) -> list[Evidence]:
    """The major ``unusable_recording`` item of a take that cannot be judged (no metric
    could be computed, or shorter than ``MIN_JUDGEABLE_S``), saying why; else []."""
    n, dur = episode.n_frames, episode.duration
    if meas.measurable and dur >= MIN_JUDGEABLE_S:
        return []
    why = [f"the recording holds {n} frame{'s' if n != 1 else ''} ({dur:.2f} s)"]
    if dur < MIN_JUDGEABLE_S:
        why.append(f"too short to judge (at least {MIN_JUDGEABLE_S:g} s)")
    if not meas.measurable:
        why.append("no telemetry metric could be computed (no usable arm or hand samples)")
    if episode.status.value == "aborted":
        why.append("the recorder stopped writing before the end of the file")
    return [Evidence(id="", kind="telemetry", metric="unusable_recording",
                     value=round(dur, 3), status="exceed", severity="major",
                     t_start=0.0, t_end=round(max(dur, 0.0), 3), source="telemetry",
                     detail=": ".join(why[:1]) + (", " + "; ".join(why[1:]) if why[1:]
                                                   else ""))]


def _motion(meas: TelemetryMeasurement) -> Motion | None:
    """The arms' motion as the static fraction saw it (None when it is undefined)."""
    ev_static = meas.values.evidence["static_fraction"]
    sc = ev_static.scalars
    if not sc.get("defined"):
        return None
    inp = meas.inp
    return Motion(t=inp.t, still=ev_static.arrays["still"],
                  active_start=float(inp.t[int(sc["active_start"])]) if inp.n else 0.0,
                  active_end=inp.duration(0, int(sc["active_stop"])))


def _trim(meas: TelemetryMeasurement) -> Trim | None:
    """The idle ends found by the static fraction (None when it is undefined)."""
    sc = meas.values.evidence["static_fraction"].scalars
    if not sc.get("defined"):
        return None
    return ev.trim_of(sc["lead_in_s"], sc["lead_out_s"])


def _num(x: float | None) -> float | None:
    if x is None or x != x:  # NaN
        return None
    return round(float(x), 6)


def assess(episode: Episode, task: Task, backends: Backends | None = None,
           context: Context | None = None, *,
           traced: tuple[list[SemanticUpdate], float] | None = None) -> Assessment:
    """Assess one episode (see the module docstring for the stages). ``traced``: the
    semantic backend's trace of this episode and its cost in ms, computed beforehand
    (``assess_many``)."""
    backends = backends or Backends()
    context = context or Context()
    timings: dict[str, float] = {}
    settings = task.analysis
    t_start = time.perf_counter()
    episode = with_usable_rate(episode)

    th = resolve(task)
    meas = _timed(timings, "telemetry", lambda: measure(episode, settings.segment_seconds,
                                                        th.metric_config()))
    segments, tele_items = _segments(meas, th, settings.near_fraction)

    plan = list(task.plan)
    trace: list[SemanticUpdate] = []
    kin_trace: list[SemanticUpdate] = []
    notes = list(backends.notes)
    semantic, kinematic = backends.semantic, backends.kinematic
    if semantic is not None and episode.n_frames > 1:
        times = update_times(episode.duration, settings.update_seconds)
        if traced is not None:
            trace, timings["semantic"] = traced[0], round(traced[1], 3)
        else:
            try:
                trace = _timed(timings, "semantic",
                               lambda: semantic.trace(episode, task, times))
            except IncompatibleEpisodeError as e:
                notes.append(f"no semantic trace ({e}): the verdict uses telemetry alone")
        if kinematic is not None and kinematic is not semantic:
            try:
                kin_trace = _timed(timings, "kinematic",
                                   lambda: kinematic.trace(episode, task, times))
            except IncompatibleEpisodeError as e:
                notes.append(f"no kinematic cross-check ({e})")
    if trace and kin_trace:
        from dqaf_tui.analysis.fusion import fuse

        trace, fusion_notes = fuse(trace, kin_trace)
        notes += fusion_notes
    if trace:
        trace, settled = settle(trace, len(plan), _end_state(backends, episode))
        notes += [f"completion: {settled}"] if settled else []
    motion = _motion(meas)
    sem_items = trace_anomalies(trace, len(plan), episode.duration, motion=motion) \
        if trace else []
    retraces = _timed(timings, "retrace", lambda: _retraces(meas))
    sem_items = fuse_regressions(sem_items, retraces)
    trim = _trim(meas)
    idle = ev.idle_ends(trim, episode.duration) if trim is not None else []

    unusable = _unusable(episode, meas)
    items = ev.number(ev.align(tele_items + idle + sem_items + unusable, trace, segments))
    errors = ErrorCounts(
        major=sum(1 for e in items if e.severity == "major" and e.status == "exceed"),
        minor=sum(1 for e in items if e.severity == "minor" and e.status == "exceed"))

    subs = {n: sc.metric_subscore(meas.episode_values.get(n), meas.segment_values(n),
                                  th.get("episode", n), th.get("segment", n)) for n in METRICS}
    weights = {**sc.DEFAULT_WEIGHTS, **settings.weights}
    tele_score = sc.weighted_score(subs, weights)
    sem = sc.semantic_subscore(trace)
    completed = sc.plan_completed(trace, len(plan))
    joint = sc.weighted_score({**subs, "semantic": sem}, weights) if sem is not None else tele_score
    verdict = sc.verdict(errors.major, completed, settings.max_major_for_pass)
    basis = "telemetry+semantic" if trace else "telemetry"
    warnings = list(dict.fromkeys([*episode.warnings, *meas.notes]))
    if unusable:
        tele_score = joint = 0.0
        verdict, basis = "fail", "unmeasurable"
        warnings.append(f"{unusable[0].detail}: the episode cannot be judged and does "
                        "not pass")
    rounded = {k: round(v, 4) for k, v in subs.items() if v is not None}
    if sem is not None:
        rounded["semantic"] = round(sem, 4)

    report = Assessment(
        episode=EpisodeInfo(
            id=episode.id, path=str(episode.path), format=episode.source_format.value,
            task=task.name, operator=context.operator, duration_s=round(episode.duration, 3),
            frames=episode.n_frames, fps=episode.fps, status=episode.status.value,
            robot=episode.robot.name, cameras=sorted(episode.frames),
            warnings=warnings),
        quality=Quality(score=joint, telemetry_score=tele_score,
                        semantic_score=None if sem is None else round(10 * sem, 3),
                        subscores=rounded),
        metrics={n: _num(v) for n, v in meas.episode_values.items()},
        thresholds=th.report_info(),
        segments=segments, semantic_trace=trace, kinematic_trace=kin_trace,
        evidence=items, errors=errors,
        verdict=verdict,
        verdict_basis=basis,
        plan=plan, plan_completed=completed, trim=trim,
        provenance=Provenance(
            version=__version__,
            semantic_backend=backends.semantic.name if backends.semantic else "none",
            feedback_backend=backends.feedback.name, task_source=context.task_source,
            notes=notes + ([] if trace else [
                "no semantic trace (no reference demonstration or model): "
                "the verdict uses telemetry alone"])))
    feedback = _timed(timings, "feedback", lambda: backends.feedback.write(report, task))
    timings["total"] = round((time.perf_counter() - t_start) * 1000.0, 3)
    report.feedback = feedback
    prov = report.provenance
    prov.timings_ms = timings
    prov.semantic_backend = served_by(backends.semantic, episode, prov.semantic_backend)
    prov.feedback_backend = served_by(backends.feedback, episode.id, prov.feedback_backend)
    for stage in (backends.semantic, backends.feedback):
        log = log_of(stage)
        if log is not None:
            prov.notes += [n for n in log.notes(episode.id) if n not in prov.notes]
    return report


def assess_many(episodes: Sequence[Episode], task: Task, backends: Backends | None = None,
                context: Context | None = None) -> list[Assessment]:
    """:func:`assess` of each episode: the same reports. When the semantic backend can
    trace several episodes in one pass (``trace_many``, the kinematic backend) their
    traces are computed together first, and each report's semantic time is its share
    of that pass. If the shared pass fails, each episode is assessed on its own."""
    backends = backends or Backends()
    semantic = backends.semantic
    if not isinstance(semantic, BatchTracing) or backends.kinematic is not None \
            or len(episodes) < 2:
        return [assess(ep, task, backends, context) for ep in episodes]
    eps = [with_usable_rate(ep) for ep in episodes]
    todo = [ep for ep in eps if ep.n_frames > 1]
    step = task.analysis.update_seconds
    t0 = time.perf_counter()
    try:
        traces = semantic.trace_many(todo, task,
                                     [update_times(ep.duration, step) for ep in todo])
    except IncompatibleEpisodeError:  # one of them: each on its own says which
        return [assess(ep, task, backends, context) for ep in episodes]
    share = (time.perf_counter() - t0) * 1000.0 / max(len(todo), 1)
    ready = {id(ep): (tr, share) for ep, tr in zip(todo, traces, strict=True)}
    return [assess(ep, task, backends, context, traced=ready.get(id(ep))) for ep in eps]

