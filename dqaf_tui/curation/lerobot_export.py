"""Assessed episodes into a LeRobot dataset, with a manifest of what was kept and why.

:func:`plan_export` decides, for every episode of the tree (the store's records, in the
natural order of their keys), whether it goes into the dataset; :func:`write_export`
writes the kept ones (:mod:`.lerobot_writer`) into a fresh folder and the manifest
beside the metadata (``meta/dqaf_manifest.json``).

An episode is dropped, with its reason in the manifest, when (first that applies):

1. it could not be read or assessed, or is still being recorded (from the refresh);
2. the filter leaves it out (``Filter.why_not``: decision, score, verdict, task,
   operator, expert);
3. it cannot be read now;
4. its rate, rounded to whole Hz, or its robot profile is not the dataset's (the most
   common among the episodes still in, ties to the first in key order): one dataset
   has one ``fps`` and one feature layout;
5. it lacks a camera of the dataset (the union of the cameras of the episodes still
   in; LeRobot needs every camera in every episode), unless video is off;
6. its kept rows hold NaN in ``state``/``command``, or fewer than 2 rows are kept.

Kept rows: all of them, or with ``trim_idle`` the span of :func:`.trim.kept_span` under
the report's ``trim`` (``cut_start_s``, ``cut_end_s``); a report without one keeps all
rows (noted). Exported time is ``frame_index / fps``: where the source's kept times
depart from that grid by more than 1 ms (dropped frames, a jittery clock) the
manifest notes the largest departure.

Per kept episode the assessment travels along as episode metadata (``dqaf/source_key``,
``dqaf/score``, ``dqaf/telemetry_score``, ``dqaf/verdict``, ``dqaf/decision``,
``dqaf/assessment_id``, ``dqaf/cut_start_s``, ``dqaf/cut_end_s``). The manifest is
JSON with sorted keys, floats rounded to 6 decimals and no time of the export, so the
same store, recordings and options give the same bytes.
"""

from __future__ import annotations

import re
import shutil
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from dqaf_tui import __version__
from dqaf_tui.analytics.manifest import Filter
from dqaf_tui.analytics.records import EpisodeRecord
from dqaf_tui.curation import lerobot_layout as L
from dqaf_tui.curation.lerobot_writer import DatasetWriter, write_json
from dqaf_tui.curation.trim import Span, kept_span
from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError, UsageError
from dqaf_tui.sources.detect import natural_key

#: Departure (s) of the source's times from the exported grid worth a note.
GRID_NOTE_S = 1e-3

if TYPE_CHECKING:
    from dqaf_tui.session import Session
    from dqaf_tui.sources.detect import EpisodeHandle

Loader = Callable[[EpisodeRecord], Episode]
T = TypeVar("T")


class RecordLoader:
    """Reads the episode of a record again: its path found as the refresh found it
    (with the task's robot and MCAP topics), a LeRobot episode by the id ending its
    key; the handles of one path are found once."""

    def __init__(self, session: Session) -> None:
        self.session = session
        self._found: dict[str, list[EpisodeHandle]] = {}

    def __call__(self, record: EpisodeRecord) -> Episode:
        from dqaf_tui.episode import SourceFormat
        from dqaf_tui.errors import EpisodeReadError
        from dqaf_tui.sources.detect import discover

        path = Path(record.path)
        if record.path not in self._found:
            task, _ = self.session.task_for(path)
            self._found[record.path] = discover(path, robot_hint=task.robot,
                                                mcap_topics=task.mcap)
        handles = self._found[record.path]
        if handles and handles[0].format is SourceFormat.LEROBOT:
            ident = record.key.rsplit("/", 1)[-1]
            handles = [h for h in handles if h.id == ident]
        if not handles:
            raise EpisodeReadError(path, f"holds no episode {record.key!r} any more")
        return handles[0].load()


@dataclass(frozen=True)
class ExportOptions:
    """``version``: ``v3.0`` or ``v2.1``; ``trim_idle``: cut the idle ends;
    ``video``: write the camera streams."""

    version: str = L.V30
    trim_idle: bool = False
    video: bool = True


@dataclass
class Kept:
    """One episode going into the dataset."""

    record: EpisodeRecord
    span: Span
    task: str
    fps: int
    robot: str
    robot_type: str
    cameras: dict[str, tuple[int, int]]
    cut_s: tuple[float, float]
    notes: list[str] = field(default_factory=list)

    @property
    def key(self) -> str:
        return self.record.key


@dataclass
class Plan:
    """The dataset's rate, profile and cameras, the episodes kept (in order) and
    dropped (key, path, reason)."""

    fps: int = 0
    robot: str = ""
    joint_names: list[str] = field(default_factory=list)
    robot_type: str = ""
    cameras: dict[str, tuple[int, int]] = field(default_factory=dict)
    kept: list[Kept] = field(default_factory=list)
    dropped: list[dict[str, str]] = field(default_factory=list)

    def drop(self, key: str, path: str, reason: str) -> None:
        self.dropped.append({"key": key, "path": path, "reason": reason})


def _cut(report: dict[str, Any]) -> tuple[float, float] | None:
    trim = report.get("trim")
    if not isinstance(trim, dict):
        return None
    a, b = trim.get("cut_start_s"), trim.get("cut_end_s")
    if not isinstance(a, int | float) or not isinstance(b, int | float):
        return None
    return float(a), float(b)


def camera_name(name: str) -> str:
    """A camera's name in the dataset (``observation.images.<name>``): LeRobot's feature
    names hold no ``/``, so an MCAP topic ``/camera/head/compressed`` becomes
    ``camera_head_compressed`` (characters other than letters, digits, ``_ . -``
    become ``_``, leading and trailing ones dropped)."""
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.") or "camera"


def with_dataset_cameras(ep: Episode) -> Episode:
    """``ep`` with its frame sources under their dataset names (:func:`camera_name`)."""
    ep.frames = {camera_name(k): v for k, v in sorted(ep.frames.items())}
    return ep


def _cameras(ep: Episode, t0: float) -> dict[str, tuple[int, int]]:
    """Camera -> (height, width) of the image nearest the first kept row; cameras whose
    image does not decode are left out."""
    from dqaf_tui.curation.lerobot_video import CameraFrames

    out: dict[str, tuple[int, int]] = {}
    for name, src in sorted(with_dataset_cameras(ep).frames.items()):
        if len(src.times()) == 0:
            continue
        img = CameraFrames(src).bgr_at(t0)
        if img is not None:
            out[name] = (int(img.shape[0]), int(img.shape[1]))
    return out


def _candidate(r: EpisodeRecord, ep: Episode, options: ExportOptions,
               ) -> Kept | str:
    """The episode as a kept candidate, or why it cannot be one."""
    cut = _cut(r.report) if options.trim_idle else (0.0, 0.0)
    notes: list[str] = []
    if cut is None:
        notes.append("no trim in the report: every frame kept")
        cut = (0.0, 0.0)
    span = kept_span(ep.t, *cut)
    if span.kept < 2:
        return f"the trim keeps {span.kept} of {ep.n_frames} frames"
    sl = slice(span.start, span.stop)
    bad = ~(np.isfinite(ep.state[sl]).all(axis=1) & np.isfinite(ep.command[sl]).all(axis=1))
    if bad.any():
        return f"NaN or missing values in state/action in {int(bad.sum())} kept frames"
    fps = round(ep.fps)
    t = ep.t[sl] - ep.t[span.start]
    dev = float(np.abs(t - np.arange(span.kept) / fps).max())
    if dev > GRID_NOTE_S:
        notes.append(f"source times depart from the {fps} Hz grid by up to {dev:.3f} s: "
                     "exported at frame_index / fps")
    if ep.status.value != "complete":
        notes.append(f"recording status {ep.status.value}")
    task = ep.task_text or r.recorded_task or "unknown"
    robot_type = str(ep.meta.get("robot_type") or ep.robot.name)
    cams = _cameras(ep, float(ep.t[span.start])) if options.video else {}
    return Kept(r, span, task, fps, ep.robot.name, robot_type, cams, cut, notes)


def plan_export(records: Sequence[EpisodeRecord], flt: Filter, options: ExportOptions,
                load: Loader, failures: Sequence[tuple[str, str]] = (),
                in_progress: Sequence[str] = ()) -> Plan:
    """What goes into the dataset (module docstring). ``load`` reads a record's episode
    (raises :class:`DqafError` or OSError when it cannot)."""
    plan = Plan()
    for key, message in failures:
        plan.drop(key, "", f"cannot be read or assessed: {message}")
    for key in in_progress:
        plan.drop(key, "", "still being recorded or analysed")
    candidates: list[tuple[Kept, list[str]]] = []
    joint_names: dict[str, list[str]] = {}
    for r in sorted(records, key=lambda r: natural_key(r.key)):
        if r.assessment is None:
            plan.drop(r.key, r.path, "not assessed")
            continue
        why = flt.why_not(r)
        if why is not None:
            plan.drop(r.key, r.path, why)
            continue
        try:
            ep = load(r)
        except (DqafError, OSError) as e:
            plan.drop(r.key, r.path, f"cannot be read: {e}")
            continue
        cand = _candidate(r, ep, options)
        if isinstance(cand, str):
            plan.drop(r.key, r.path, cand)
            continue
        joint_names[ep.robot.name] = list(ep.robot.joint_names)
        candidates.append((cand, sorted(ep.frames)))
    if not candidates:
        return plan
    plan.fps = _most_common([c.fps for c, _ in candidates])
    plan.robot = _most_common([c.robot for c, _ in candidates])
    plan.joint_names = joint_names[plan.robot]
    fitting = []
    for c, _ in candidates:
        if c.fps != plan.fps:
            plan.drop(c.key, c.record.path, f"recorded at {c.fps} Hz, the dataset at "
                                            f"{plan.fps} Hz")
        elif c.robot != plan.robot:
            plan.drop(c.key, c.record.path, f"robot profile {c.robot}, the dataset's is "
                                            f"{plan.robot}")
        else:
            fitting.append(c)
    cams = sorted({cam for c in fitting for cam in c.cameras})
    for cam in cams:
        plan.cameras[cam] = _most_common([c.cameras[cam] for c in fitting if cam in c.cameras])
    for c in fitting:
        missing = [cam for cam in cams if cam not in c.cameras]
        if missing:
            plan.drop(c.key, c.record.path, f"no images for camera {', '.join(missing)} (every "
                      "episode of a LeRobot dataset has every camera; --no-video exports "
                      "telemetry only)")
            continue
        for cam in cams:
            if c.cameras[cam] != plan.cameras[cam]:
                h, w = c.cameras[cam]
                c.notes.append(f"camera {cam} is {w}x{h}: resized to "
                               f"{plan.cameras[cam][1]}x{plan.cameras[cam][0]}")
        plan.kept.append(c)
    plan.robot_type = plan.kept[0].robot_type if plan.kept else ""
    return plan


def _most_common(values: Sequence[T]) -> T:
    """The most common value, ties to the first seen."""
    counts = Counter(values)
    best = max(counts.values())
    return next(v for v in values if counts[v] == best)


def _num(x: Any) -> Any:
    return round(float(x), 6) if isinstance(x, int | float) and not isinstance(x, bool) else x


def _extra(k: Kept) -> dict[str, Any]:
    r, a, d = k.record, k.record.assessment, k.record.decision
    return {"dqaf/source_key": r.key,
            "dqaf/score": None if a is None else _num(a.score),
            "dqaf/telemetry_score": None if a is None else _num(a.telemetry_score),
            "dqaf/verdict": None if a is None else a.verdict,
            "dqaf/decision": None if d is None else d.action.value,
            "dqaf/assessment_id": None if a is None else a.id,
            "dqaf/cut_start_s": _num(k.cut_s[0]), "dqaf/cut_end_s": _num(k.cut_s[1])}


@dataclass
class ExportResult:
    """The dataset written: its folder, episodes and frames kept, the manifest."""

    out: Path
    episodes: int
    frames: int
    manifest: dict[str, Any]


def prepare_out(out: Path, overwrite: bool) -> Path:
    """The temporary folder the dataset is built in (beside ``out``). Raises
    :class:`UsageError` when ``out`` exists and is not empty, unless ``overwrite`` and it
    is an earlier export (it holds ``meta/dqaf_manifest.json``)."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())) \
            and not (overwrite and (out / L.MANIFEST_PATH).is_file()):
        raise UsageError(f"{out} exists and is not empty (--overwrite replaces an "
                             "earlier export)")
    tmp = out.parent / f".{out.name}.partial"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir(parents=True)
    return tmp


def write_export(out: Path, plan: Plan, options: ExportOptions, load: Loader,
                 selection: dict[str, Any], source: str, overwrite: bool = False,
                 progress: Callable[[str], None] | None = None) -> ExportResult:
    """Write the planned dataset to ``out`` (built beside it, then moved into place)
    and its manifest; an episode that cannot be read again is dropped. Raises
    :class:`DqafError` naming the commonest reasons when no episode is kept (an empty
    dataset is never written)."""
    if not plan.kept:
        raise DqafError(f"no episode to export: {len(plan.dropped)} left out ("
                        f"{_reasons(plan.dropped)})")
    tmp = prepare_out(out, overwrite)
    try:
        writer = DatasetWriter(tmp, options.version, plan.fps or 30, plan.joint_names,
                               plan.cameras, plan.robot_type)
        kept_rows: list[dict[str, Any]] = []
        for k in plan.kept:
            if progress is not None:
                progress(k.key)
            try:
                ep = with_dataset_cameras(load(k.record))
                written = writer.add(ep, k.span, k.task, _extra(k))
            except (DqafError, OSError) as e:
                plan.drop(k.key, k.record.path, f"cannot be read: {e}")
                continue
            notes = list(k.notes) + [f"{n} frames of camera {cam} could not be decoded: the "
                                     "previous image held" for cam, n in
                                     sorted(written.undecodable.items())]
            kept_rows.append(_kept_row(k, written.index, notes))
        info = writer.finish()
        manifest = _manifest(plan, options, info, kept_rows, selection, source, writer.codec)
        write_json(tmp / L.MANIFEST_PATH, manifest, sort_keys=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if out.exists():
        shutil.rmtree(out)
    tmp.rename(out)
    return ExportResult(out, len(kept_rows), int(info["total_frames"]), manifest)


def _reasons(dropped: Sequence[dict[str, str]], shown: int = 3) -> str:
    """The commonest reasons, with their counts (the words before any parenthesis)."""
    counts = Counter(d["reason"].split(" (")[0] for d in dropped)
    return "; ".join(f"{n} x {why}" for why, n in counts.most_common(shown)) or "none found"


def _kept_row(k: Kept, index: int, notes: list[str]) -> dict[str, Any]:
    r, a, d = k.record, k.record.assessment, k.record.decision
    return {"episode_index": index, "key": r.key, "path": r.path, "task": k.task,
            "source_frames": k.span.n, "frames": k.span.kept,
            "cut_start_frames": k.span.cut_start, "cut_end_frames": k.span.cut_end,
            "cut_start_s": _num(k.cut_s[0]), "cut_end_s": _num(k.cut_s[1]),
            "score": None if a is None else _num(a.score),
            "telemetry_score": None if a is None else _num(a.telemetry_score),
            "verdict": None if a is None else a.verdict,
            "decision": None if d is None else d.action.value,
            "assessment_id": None if a is None else a.id, "notes": notes}


def _manifest(plan: Plan, options: ExportOptions, info: dict[str, Any],
              kept: list[dict[str, Any]], selection: dict[str, Any], source: str,
              codec: str) -> dict[str, Any]:
    return {
        "schema_version": 1, "tool": "dqaf-tui", "tool_version": __version__,
        "source": source,
        "dataset": {"codebase_version": options.version, "fps": info["fps"],
                    "robot": plan.robot, "robot_type": plan.robot_type,
                    "cameras": sorted(plan.cameras), "video_codec": codec or None,
                    "episodes": info["total_episodes"], "frames": info["total_frames"],
                    "tasks": info["total_tasks"]},
        "selection": {**selection, "trim_idle": options.trim_idle, "video": options.video},
        "kept": kept,
        "dropped": sorted(plan.dropped, key=lambda d: natural_key(d["key"])),
        "frames_cut": sum(int(r["cut_start_frames"]) + int(r["cut_end_frames"]) for r in kept),
    }
