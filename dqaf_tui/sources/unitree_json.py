"""Reader of Unitree xr_teleoperate episode folders (``data.json`` + ``colors/``).

Reads exactly what ``teleop/utils/episode_writer.py`` writes (``recording-format.md``):

- v1.3+ incremental files, complete or unterminated (recorder killed or still
  recording: read up to the last complete frame, status ``aborted`` or ``recording``);
- pre-v1.3 files written at once, avp-era ``left_hand``/``right_hand`` keys and
  ``"body": null``; any recording rate (``info.image.fps``); unknown keys ignored;
- ``t = idx / fps``: dropped frames (gaps in ``idx``) leave gaps in time and are
  reported; duplicate or decreasing ``idx`` frames are dropped and reported;
- a missing or malformed value gives NaN in that frame's columns, with a warning
  counting the frames affected; images referenced but absent are reported and skipped.

:class:`UnitreeLiveReader` is the incremental form for a growing episode: each
``poll()`` parses only the bytes appended since the last one (``json_tail``).
The recording is never written to.
"""

from __future__ import annotations

import math
import os
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from dqaf_tui.episode import Episode, EpisodeStatus, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.robots import PART_ORDER, BodyPart, RobotProfile, profile_for_ee_length
from dqaf_tui.sources.frames import JpegFrames
from dqaf_tui.sources.json_tail import DataJsonTail

DATA_FILE = "data.json"
_KEYS = {
    BodyPart.LEFT_ARM: ("left_arm",),
    BodyPart.RIGHT_ARM: ("right_arm",),
    BodyPart.LEFT_HAND: ("left_ee", "left_hand"),
    BodyPart.RIGHT_HAND: ("right_ee", "right_hand"),
}
DEFAULT_FPS = 30.0


def is_unitree_episode(path: Path) -> bool:
    """A folder holding ``data.json`` (or, pre-v1.3 while recording, only ``colors/``)."""
    return path.is_dir() and (path / DATA_FILE).is_file()


def _qpos(group: Any, keys: tuple[str, ...]) -> list[Any] | None:
    """The ``qpos`` list of the first present key, or None if absent/malformed."""
    if not isinstance(group, dict):
        return None
    for k in keys:
        if k in group:
            v = group[k]
            if v is None:
                return []
            q = v.get("qpos") if isinstance(v, dict) else None
            return q if isinstance(q, list) else None
    return None


@dataclass
class FrameRows:
    """Accumulates recorder frames as numeric rows in the profile's column layout."""

    robot: RobotProfile | None = None
    robot_hint: str | None = None
    idx: list[int] = field(default_factory=list)
    state_rows: list[np.ndarray] = field(default_factory=list)
    command_rows: list[np.ndarray] = field(default_factory=list)
    colors: list[dict[str, str]] = field(default_factory=list)
    bad: Counter[str] = field(default_factory=Counter)
    notes: list[str] = field(default_factory=list)
    dropped_order: int = 0
    _pending: list[dict[str, Any]] = field(default_factory=list)

    def _choose_robot(self, frames: list[dict[str, Any]]) -> None:
        lengths = Counter()
        for fr in frames[:50]:
            for kind in ("states", "actions"):
                for part in (BodyPart.LEFT_HAND, BodyPart.RIGHT_HAND):
                    q = _qpos(fr.get(kind), _KEYS[part])
                    if q is not None:
                        lengths[len(q)] += 1
        n = lengths.most_common(1)[0][0] if lengths else 0
        try:
            self.robot = profile_for_ee_length(n, self.robot_hint)
        except (ValueError, KeyError) as e:
            raise EpisodeReadError("data.json", str(e)) from None
        if self.robot_hint is None and n == 6:
            self.notes.append("6 hand values per side: Inspire assumed (set robot = "
                              "\"g1_brainco\" in the task file for BrainCo hands)")

    def add(self, frames: list[dict[str, Any]]) -> int:
        """Convert frames; returns how many rows were added."""
        if not frames:
            return 0
        if self.robot is None:
            self._pending.extend(frames)
            if len(self._pending) < 5 and not any(
                    _qpos(f.get("states"), _KEYS[BodyPart.LEFT_ARM]) for f in self._pending):
                return 0
            frames, self._pending = self._pending, []
            self._choose_robot(frames)
        assert self.robot is not None
        sizes = self.robot.part_sizes()
        added = 0
        for fr in frames:
            raw_idx = fr.get("idx")
            if isinstance(raw_idx, bool) or not isinstance(raw_idx, int):
                self.bad["idx"] += 1
                raw_idx = (self.idx[-1] + 1) if self.idx else 0
            if self.idx and raw_idx <= self.idx[-1]:
                self.dropped_order += 1
                continue
            rows = []
            for kind in ("states", "actions"):
                row = np.full(self.robot.dim, np.nan)
                col = 0
                for part in PART_ORDER:
                    k = sizes[part]
                    if k == 0:
                        continue
                    q = _qpos(fr.get(kind), _KEYS[part])
                    if q is None or len(q) != k:
                        self.bad[f"{kind}.{_KEYS[part][0]}.qpos"] += 1
                    else:
                        try:
                            row[col:col + k] = np.asarray(q, dtype=np.float64)
                        except (TypeError, ValueError):
                            self.bad[f"{kind}.{_KEYS[part][0]}.qpos"] += 1
                    col += k
                rows.append(row)
            colors = fr.get("colors")
            self.colors.append({str(c): p for c, p in colors.items() if isinstance(p, str)}
                               if isinstance(colors, dict) else {})
            self.idx.append(raw_idx)
            self.state_rows.append(rows[0])
            self.command_rows.append(rows[1])
            added += 1
        return added

    def flush(self) -> None:
        """Decide the robot from whatever frames are pending (end of input)."""
        if self._pending:
            frames, self._pending = self._pending, []
            self._choose_robot(frames)
            self.add(frames)

    def warnings(self) -> list[str]:
        out = list(self.notes)
        gaps = np.diff(np.asarray(self.idx)) - 1 if len(self.idx) > 1 else np.zeros(0)
        missing = int(gaps[gaps > 0].sum()) if gaps.size else 0
        if missing:
            out.append(f"dropped frames: {missing} missing idx values in "
                       f"{int((gaps > 0).sum())} gaps (time kept as idx / fps)")
        if self.idx and self.idx[0] != 0:
            out.append(f"first frame has idx {self.idx[0]}, not 0")
        if self.dropped_order:
            out.append(f"{self.dropped_order} frames with a repeated or decreasing idx "
                       "were ignored")
        for key, n in sorted(self.bad.items()):
            out.append(f"{n} frames with a missing or malformed {key} (values set to NaN)")
        if self.state_rows:
            st = np.vstack(self.state_rows)
            cm = np.vstack(self.command_rows)
            for name, arr in (("state", st), ("command", cm)):
                nonfinite = ~np.isfinite(arr)
                if nonfinite.any() and not self.bad:
                    out.append(f"{int(nonfinite.any(axis=1).sum())} frames with NaN or "
                               f"infinite {name} values")
        return out


def _fps(header: dict[str, Any], notes: list[str]) -> float:
    info = header.get("info")
    fps = None
    if isinstance(info, dict) and isinstance(info.get("image"), dict):
        fps = info["image"].get("fps")
    if isinstance(fps, int | float) and not isinstance(fps, bool) and math.isfinite(fps) \
            and fps > 0:
        return float(fps)
    notes.append(f"info.image.fps missing or invalid ({fps!r}): {DEFAULT_FPS:g} Hz assumed")
    return DEFAULT_FPS


def _task_text(header: dict[str, Any]) -> str | None:
    text = header.get("text")
    if isinstance(text, dict) and isinstance(text.get("goal"), str):
        return text["goal"]
    return None


def _build(folder: Path, header: dict[str, Any], rows: FrameRows,
           status: EpisodeStatus, extra: list[str]) -> Episode:
    rows.flush()
    if rows.robot is None or not rows.idx:
        raise EpisodeReadError(folder / DATA_FILE, "holds no complete frame")
    notes: list[str] = []
    fps = _fps(header, notes)
    idx = np.asarray(rows.idx, dtype=np.float64)
    t = (idx - idx[0]) / fps
    warnings = notes + extra + rows.warnings()
    frames = _camera_sources(folder, rows, t, warnings)
    ep = Episode(id=folder.name, path=folder, source_format=SourceFormat.UNITREE_JSON,
                 robot=rows.robot, fps=fps, t=t, state=np.vstack(rows.state_rows),
                 command=np.vstack(rows.command_rows), status=status, frames=frames,
                 task_text=_task_text(header),
                 meta={"idx0": int(rows.idx[0]), "text": header.get("text"),
                       "version": (header.get("info") or {}).get("version")
                       if isinstance(header.get("info"), dict) else None})
    for w in warnings:
        ep.warn(w)
    return ep


def _camera_sources(folder: Path, rows: FrameRows, t: np.ndarray,
                    warnings: list[str]) -> dict[str, JpegFrames]:
    """Group image references per camera; check existence with one directory listing."""
    try:
        present = set(os.listdir(folder / "colors"))
    except OSError:
        present = set()
    per_cam: dict[str, tuple[list[float], list[Path]]] = {}
    missing: Counter[str] = Counter()
    for ti, colors in zip(t, rows.colors, strict=True):
        for cam, rel in colors.items():
            name = rel.replace("\\", "/").rsplit("/", 1)[-1]
            if name not in present:
                missing[cam] += 1
                continue
            ts, ps = per_cam.setdefault(cam, ([], []))
            ts.append(float(ti))
            ps.append(folder / "colors" / name)
    for cam, n in sorted(missing.items()):
        warnings.append(f"camera {cam}: {n} referenced images are missing")
    if not per_cam and not missing:
        warnings.append("no camera images recorded")
    return {cam: JpegFrames(cam, np.asarray(ts), ps) for cam, (ts, ps) in sorted(per_cam.items())}


def _check_folder(folder: Path) -> Path:
    data = folder / DATA_FILE
    if not folder.exists():
        raise EpisodeReadError(folder, "no such episode folder")
    if not folder.is_dir():
        raise EpisodeReadError(folder, "is not a folder")
    if data.is_dir():
        raise EpisodeReadError(data, "is a directory, not a file")
    if not data.exists():
        raise EpisodeReadError(folder, "holds no data.json (not an episode, or a pre-v1.3 "
                                       "recording that is still being recorded)")
    return data


def read_unitree_episode(folder: Path | str, robot: str | None = None,
                         unterminated: EpisodeStatus = EpisodeStatus.ABORTED) -> Episode:
    """Read one episode folder.

    ``robot`` is a profile name hint (from the task file). A file that does not end
    the document is read up to its last complete frame and gets status
    ``unterminated`` (``aborted`` by default; the watcher asks for ``recording``).
    """
    folder = Path(folder)
    data = _check_folder(folder)
    try:
        raw = data.read_bytes()
    except OSError as e:
        raise EpisodeReadError(data, f"cannot be read ({e.strerror or e})") from None
    if not raw.strip():
        raise EpisodeReadError(data, "is empty")
    doc: Any = None
    try:
        doc = orjson.loads(raw)
    except orjson.JSONDecodeError:
        doc = None  # NaN literals (stdlib json writes them) or an unterminated file
    if isinstance(doc, dict) and isinstance(doc.get("data"), list):
        rows = FrameRows(robot_hint=robot)
        rows.add([f for f in doc["data"] if isinstance(f, dict)])
        extra = []
        if len(rows.idx) + rows.dropped_order < len(doc["data"]):
            extra.append("some data entries are not frame objects; skipped")
        return _build(folder, doc, rows, EpisodeStatus.COMPLETE, extra)
    live = UnitreeLiveReader(folder, robot=robot)
    live.poll()
    ep = live.episode()
    if ep.status is EpisodeStatus.RECORDING:
        ep.status = unterminated
        ep.warn(f"data.json is unterminated: read {ep.n_frames} complete frames "
                f"({'recorder killed' if unterminated is EpisodeStatus.ABORTED else 'still recording'})")
    return ep


class UnitreeLiveReader:
    """Incremental reader of an episode folder whose ``data.json`` may be growing.

    ``poll()`` returns the number of new complete frames; ``episode()`` builds an
    Episode of every frame read so far (status ``recording`` until the file is
    terminated, then ``complete``).
    """

    def __init__(self, folder: Path | str, robot: str | None = None) -> None:
        self.folder = Path(folder)
        self.tail = DataJsonTail(_check_folder(self.folder))
        self.rows = FrameRows(robot_hint=robot)

    def poll(self) -> int:
        try:
            frames = self.tail.poll()
        except OSError as e:
            raise EpisodeReadError(self.tail.path, f"cannot be read ({e.strerror or e})") from None
        return self.rows.add(frames)

    @property
    def terminated(self) -> bool:
        return self.tail.terminated

    @property
    def n_frames(self) -> int:
        return len(self.rows.idx)

    def episode(self) -> Episode:
        status = EpisodeStatus.COMPLETE if self.tail.terminated else EpisodeStatus.RECORDING
        return _build(self.folder, self.tail.header, self.rows, status, list(self.tail.problems))

