"""Reader of Unitree xr_teleoperate episode folders (``data.json`` + ``colors/``).

Reads exactly what ``teleop/utils/episode_writer.py`` writes (``recording-format.md``):

- v1.3+ incremental files, complete or unterminated (recorder killed or still
  recording: read up to the last complete frame, status ``aborted`` or ``recording``);
- pre-v1.3 files written at once, avp-era ``left_hand``/``right_hand`` keys and
  ``"body": null``; any recording rate (``info.image.fps``); unknown keys ignored;
- ``t = (idx - idx[0]) / fps``: dropped frames (gaps in ``idx``) leave gaps in time and
  are reported; duplicate or decreasing ``idx`` frames are dropped and reported;
- a missing or malformed value gives NaN in that frame's columns, with a warning
  naming the field and counting the frames affected; images referenced but absent
  are reported and skipped.

A complete file in the recorder's common layout is decoded against its schema in one
pass (``unitree_typed``); any other complete file is parsed in one ``orjson`` call and
converted with checks; one that ``orjson`` rejects (unterminated, ``NaN`` literals,
invalid UTF-8) goes through the incremental parser.
Frames are converted to arrays in bulk, one ``numpy`` call per body part.

:class:`UnitreeLiveReader` is the incremental form for a growing episode: each
``poll()`` parses only the bytes appended since the last one (``json_tail``).
The recording is never written to.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass, field
from itertools import chain, compress
from pathlib import Path
from typing import Any

import numpy as np
import orjson

from dqaf_tui.episode import (
    PLAUSIBLE_FPS,
    Episode,
    EpisodeState,
    FrameSource,
    SourceFormat,
    plausible_fps,
)
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.robots import HANDS, PART_ORDER, BodyPart, RobotProfile, profile_for_ee_length
from dqaf_tui.sources.data_file import (
    DATA_FILE as DATA_FILE,  # re-exported: the readers' name of the file
)
from dqaf_tui.sources.data_file import (
    MAX_DATA_BYTES,
    check_folder,
    read_capped,
    too_big,
)
from dqaf_tui.sources.frames import JpegFrames
from dqaf_tui.sources.gc_pause import paused_gc
from dqaf_tui.sources.json_tail import DataJsonTail, TooBig
from dqaf_tui.sources.recorder_activity import RECENT_WRITE_S, still_written
from dqaf_tui.sources.unitree_typed import TypedColumns, decode_typed

_KEYS = {BodyPart.LEFT_ARM: ("left_arm",), BodyPart.RIGHT_ARM: ("right_arm",),
         BodyPart.LEFT_HAND: ("left_ee", "left_hand"),
         BodyPart.RIGHT_HAND: ("right_ee", "right_hand")}
_KINDS = ("states", "actions")
_NUMBER = (float, int)
_ABSENT = object()
#: Frames looked at to tell the hand type from the recorded end-effector length.
_ROBOT_SAMPLE = 50
DEFAULT_FPS = 30.0
def is_unitree_episode(path: Path | str) -> bool:
    """A folder holding a ``data.json`` file."""
    try:
        return Path(path).is_dir() and (Path(path) / DATA_FILE).is_file()
    except OSError:
        return False


def _qpos(group: dict[str, Any], keys: tuple[str, ...]) -> Any:
    """The ``qpos`` value of the first present key (``[]`` for a null part), else None."""
    v = group.get(keys[0], _ABSENT)
    if v is _ABSENT and len(keys) > 1:
        v = group.get(keys[1], _ABSENT)
    if v is None:
        return []
    return v.get("qpos") if type(v) is dict else None


def _qpos_column(groups: list[dict[str, Any]], keys: tuple[str, ...]) -> list[Any]:
    """``_qpos(g, keys)`` of every group. The common case (every group holds the part's
    object under its first key, each with a ``qpos``) is one comprehension; anything
    else (an older key, a missing, null or malformed part) goes through ``_qpos`` per
    group, so both give the same values."""
    first = keys[0]
    try:
        return [g[first]["qpos"] for g in groups]
    except (KeyError, TypeError):
        return [_qpos(g, keys) for g in groups]


def _to_array(qs: list[Any], k: int) -> tuple[np.ndarray, np.ndarray]:
    """(values (m, k) with NaN rows where invalid, valid mask (m,)) for ``qpos`` values.

    A value is valid when it is a list of exactly ``k`` JSON numbers (not booleans,
    strings or nulls). The common all-valid case costs one type scan and one array call.
    """
    m = len(qs)
    ok = [type(q) is list and len(q) == k for q in qs]
    flat = list(chain.from_iterable(compress(qs, ok)))
    if not set(map(type, flat)).issubset(_NUMBER):
        ok = [o and all(type(x) in _NUMBER for x in q) for q, o in zip(qs, ok, strict=True)]
        flat = list(chain.from_iterable(compress(qs, ok)))
    mask = np.asarray(ok, dtype=bool)
    try:
        values = np.asarray(flat, dtype=np.float64).reshape(-1, k)
        if len(values) == m:
            return values, mask
        out = np.full((m, k), np.nan)
        out[mask] = values
    except OverflowError:
        out = np.full((m, k), np.nan)  # an integer beyond float range: convert row by row
        for i in np.flatnonzero(mask):
            try:
                out[i] = np.asarray(qs[i], dtype=np.float64)
            except OverflowError:
                mask[i] = False
    return out, mask


def _robot_notes(hand_values: int, hint: str | None) -> list[str]:
    """What the reader assumed in choosing the robot profile."""
    if hint is None and hand_values == 6:
        return ["6 hand values per side: Inspire assumed (set robot = \"g1_brainco\" "
                "in the task file for BrainCo hands)"]
    return []


@dataclass
class FrameRows:
    """Accumulates recorder frames as numeric rows in the profile's column layout."""

    robot: RobotProfile | None = None
    robot_hint: str | None = None
    path: Path = Path(DATA_FILE)
    idx: list[int] = field(default_factory=list)
    colors: list[dict[str, str]] = field(default_factory=list)
    bad: Counter[str] = field(default_factory=Counter)
    nonfinite: Counter[str] = field(default_factory=Counter)
    notes: list[str] = field(default_factory=list)
    dropped_order: int = 0
    not_objects: int = 0
    hand_key: str = "ee"
    _state: list[np.ndarray] = field(default_factory=list)
    _command: list[np.ndarray] = field(default_factory=list)
    _pending: list[dict[str, Any]] = field(default_factory=list)

    @classmethod
    def of_columns(cls, cols: TypedColumns, robot_hint: str | None, path: Path) -> FrameRows:
        """The rows of a recording decoded by ``unitree_typed`` (nothing to report but
        the robot choice)."""
        return cls(robot=cols.robot, robot_hint=robot_hint, path=path, idx=cols.idx,
                   colors=cols.colors, notes=_robot_notes(cols.hand_values, robot_hint),
                   _state=[cols.state], _command=[cols.command])

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """New (N, D) state and command arrays of every frame added so far."""
        if not self._state:
            return np.zeros((0, 0)), np.zeros((0, 0))
        for chunks in (self._state, self._command):
            chunks[:] = [np.concatenate(chunks)] if len(chunks) > 1 else chunks
        return self._state[0].copy(), self._command[0].copy()

    @staticmethod
    def _hand_lengths(frame: dict[str, Any]) -> list[int]:
        groups = [g for g in map(frame.get, _KINDS) if isinstance(g, dict)]
        return [len(q) for g in groups for p in HANDS if type(q := _qpos(g, _KEYS[p])) is list]

    def _ready(self) -> bool:
        """Enough frames to choose the robot: a frame whose four hand vectors agree."""
        if len(self._pending) >= 5:
            return True
        return any(len(ls) == 4 and len(set(ls)) == 1
                   for ls in map(self._hand_lengths, self._pending))

    def _choose_robot(self, frames: list[dict[str, Any]]) -> None:
        lengths: Counter[int] = Counter()
        for fr in frames[:_ROBOT_SAMPLE]:
            lengths.update(self._hand_lengths(fr))
            if any(isinstance(g, dict) and "left_hand" in g and "left_ee" not in g
                   for g in map(fr.get, _KINDS)):
                self.hand_key = "hand"
        n = lengths.most_common(1)[0][0] if lengths else 0
        try:
            self.robot = profile_for_ee_length(n, self.robot_hint)
        except (ValueError, KeyError) as e:
            raise EpisodeReadError(self.path, str(e).strip("'\"")) from None
        self.notes.extend(_robot_notes(n, self.robot_hint))

    def add(self, frames: list[Any]) -> int:
        """Convert frames (data entries); returns how many rows were added."""
        objs = [f for f in frames if isinstance(f, dict)]
        self.not_objects += len(frames) - len(objs)
        if not objs:
            return 0
        if self.robot is None:
            self._pending.extend(objs)
            if not self._ready():
                return 0
            objs, self._pending = self._pending, []
            self._choose_robot(objs)
        return self._convert(objs)

    def _accept(self, frames: list[dict[str, Any]]) -> list[dict[str, Any]]:
        """Frames in increasing ``idx`` order; a missing idx continues the sequence."""
        kept = []
        last = self.idx[-1] if self.idx else None
        for fr in frames:
            i = fr.get("idx")
            if type(i) is not int:
                self.bad["idx"] += 1
                i = 0 if last is None else last + 1
            if last is not None and i <= last:
                self.dropped_order += 1
                continue
            self.idx.append(i)
            kept.append(fr)
            last = i
        return kept

    def _convert(self, frames: list[dict[str, Any]]) -> int:
        assert self.robot is not None
        frames = self._accept(frames)
        m = len(frames)
        if not m:
            return 0
        sizes = self.robot.part_sizes()
        for kind, chunks in (("states", self._state), ("actions", self._command)):
            out = np.full((m, self.robot.dim), np.nan)
            # each a dict once the malformed ones are replaced (below)
            groups: list[Any] = [fr.get(kind) for fr in frames]
            present = [isinstance(g, dict) for g in groups]
            if not all(present):
                self.bad[kind] += present.count(False)
                groups = [g if p else {} for g, p in zip(groups, present, strict=True)]
            col = 0
            for part in PART_ORDER:
                k = sizes[part]
                if not k:
                    continue
                keys = _KEYS[part]
                vals, ok = _to_array(_qpos_column(groups, keys), k)
                out[:, col:col + k] = vals
                name = f"{kind}.{keys[-1] if self.hand_key == 'hand' else keys[0]}.qpos"
                self.bad[name] += int(np.count_nonzero(~ok & np.asarray(present)))
                self.nonfinite[name] += int(np.count_nonzero(~np.isfinite(vals[ok]).all(axis=1)))
                col += k
            chunks.append(out)
        for fr in frames:
            c = fr.get("colors")
            self.colors.append({str(cam): p for cam, p in c.items() if isinstance(p, str)}
                               if isinstance(c, dict) else {})
        return m

    def flush(self) -> None:
        """Decide the robot from whatever frames are pending (end of input)."""
        if self._pending:
            frames, self._pending = self._pending, []
            self._choose_robot(frames)
            self._convert(frames)

    def warnings(self) -> list[str]:
        out = list(self.notes)
        gaps = np.diff(self.idx) - 1 if len(self.idx) > 1 else np.zeros(0, dtype=np.int64)
        if missing := int(gaps[gaps > 0].sum()):
            out.append(f"dropped frames: {missing} missing idx values in "
                       f"{int((gaps > 0).sum())} gaps (time kept as idx / fps)")
        if self.idx and self.idx[0] != 0:
            out.append(f"first frame has idx {self.idx[0]}, not 0")
        if self.dropped_order:
            out.append(f"{self.dropped_order} frames with a repeated or decreasing idx ignored")
        if self.not_objects:
            out.append(f"{self.not_objects} data entries are not frame objects; skipped")
        for key, n in sorted((+self.bad).items()):
            what = "idx (numbered in sequence)" if key == "idx" else f"{key} (values set to NaN)"
            out.append(f"{n} frames with a missing or malformed {what}")
        for key, n in sorted((+self.nonfinite).items()):
            out.append(f"{n} frames with NaN or infinite values in {key}")
        return out


def _fps(header: dict[str, Any], notes: list[str]) -> float:
    info = header.get("info")
    image = info.get("image") if isinstance(info, dict) else None
    fps: Any = image.get("fps") if isinstance(image, dict) else None  # a JSON value
    if type(fps) in _NUMBER and plausible_fps(fps):
        return float(fps)
    shown = repr(fps) if type(fps) in _NUMBER else "missing" if fps is None \
        else f"a JSON {type(fps).__name__}"  # a number, never the file's text
    notes.append(f"info.image.fps missing, invalid or implausible ({shown}; a rate lies in "
                 f"{PLAUSIBLE_FPS[0]:g}-{PLAUSIBLE_FPS[1]:g} Hz): {DEFAULT_FPS:g} Hz assumed")
    return DEFAULT_FPS


def _build(folder: Path, header: dict[str, Any], rows: FrameRows,
           status: EpisodeState, extra: list[str]) -> Episode:
    rows.flush()
    if rows.robot is None or not rows.idx:
        why = f" ({'; '.join(extra)})" if extra else ""
        raise EpisodeReadError(folder / DATA_FILE, "holds no complete frame" + why)
    notes: list[str] = []
    fps = _fps(header, notes)
    idx = np.asarray(rows.idx, dtype=np.float64)
    t = (idx - idx[0]) / fps
    warnings = notes + extra + rows.warnings()
    frames = _camera_sources(folder, rows, t, warnings)
    info, text = header.get("info"), header.get("text")
    goal = text.get("goal") if isinstance(text, dict) else None
    state, command = rows.arrays()
    ep = Episode(id=folder.name, path=folder, source_format=SourceFormat.UNITREE_JSON,
                 robot=rows.robot, fps=fps, t=t, state=state, command=command,
                 status=status, frames=frames,
                 task_text=goal if isinstance(goal, str) else None,
                 meta={"idx0": int(rows.idx[0]), "text": text,
                       "version": info.get("version") if isinstance(info, dict) else None})
    for w in warnings:
        ep.warn(w)
    return ep


def _camera_sources(folder: Path, rows: FrameRows, t: np.ndarray,
                    warnings: list[str]) -> dict[str, FrameSource]:
    """Group image references per camera; check existence with one directory listing."""
    colors_dir = folder / "colors"
    try:
        present = set(os.listdir(colors_dir))
    except OSError:
        present = set()
    per_cam: dict[str, tuple[list[float], list[str]]] = {}
    missing: Counter[str] = Counter()
    for ti, colors in zip(t.tolist(), rows.colors, strict=True):
        for cam, rel in colors.items():
            name = rel.replace("\\", "/").rsplit("/", 1)[-1]
            if name not in present:
                missing[cam] += 1
                continue
            ts, names = per_cam.setdefault(cam, ([], []))
            ts.append(ti)
            names.append(name)
    for cam, n in sorted(missing.items()):
        warnings.append(f"camera {cam}: {n} referenced images are missing")
    if not per_cam and not missing:
        warnings.append("no camera images recorded")
    return {cam: JpegFrames(cam, np.asarray(ts), directory=colors_dir, names=names)
            for cam, (ts, names) in sorted(per_cam.items())}


def read_unitree_episode(folder: Path | str, robot: str | None = None,
                         unterminated: EpisodeState | None = EpisodeState.ABORTED,
                         max_bytes: int = MAX_DATA_BYTES) -> Episode:
    """Read one episode folder.

    ``robot`` is a profile name hint (from the task file). A file that does not end
    the document is read up to its last complete frame and gets status
    ``unterminated`` (``aborted`` by default; the watcher asks for ``recording``;
    None: ``recording`` if the recorder wrote in the last ``RECENT_WRITE_S``, else
    ``aborted``: ``recorder_activity.still_written``). A data.json larger than
    ``max_bytes`` is refused unread (``data_file.MAX_DATA_BYTES``).
    """
    folder = Path(folder)
    data = check_folder(folder)
    raw = read_capped(data, max_bytes)
    if unterminated is None:
        unterminated = EpisodeState.RECORDING if still_written(folder) else EpisodeState.ABORTED
    if not raw.strip():
        raise EpisodeReadError(data, "is empty")
    with paused_gc():
        if (cols := decode_typed(raw, robot)) is not None:
            return _build(folder, cols.header, FrameRows.of_columns(cols, robot, data),
                          EpisodeState.COMPLETE, [])
        try:
            doc = orjson.loads(raw)
        except orjson.JSONDecodeError:
            doc = None  # NaN literals (stdlib json writes them) or an unterminated file
        rows = FrameRows(robot_hint=robot, path=data)
        if isinstance(doc, dict) and isinstance(doc.get("data"), list):
            rows.add(doc["data"])
            return _build(folder, doc, rows, EpisodeState.COMPLETE, [])
        tail = DataJsonTail(data)
        rows.add(tail.feed(raw))
    ep = _build(folder, tail.header, rows,
                EpisodeState.COMPLETE if tail.terminated else unterminated, tail.problems)
    if not tail.terminated:
        cause = ("recorder killed" if unterminated is EpisodeState.ABORTED
                 else f"still recording: written in the last {RECENT_WRITE_S:g} s")
        ep.warn(f"data.json is unterminated: read {ep.n_frames} complete frames ({cause})")
        if tail.pending_chars:
            ep.warn(f"data.json ends with {tail.pending_chars} characters that do not "
                    "form a complete frame (ignored)")
    return ep


class UnitreeLiveReader:
    """Incremental reader of an episode folder whose ``data.json`` may be growing.

    ``poll()`` returns the number of new complete frames; ``episode()`` builds an
    Episode of every frame read so far (status ``recording`` until the file is
    terminated, then ``complete``).
    """

    def __init__(self, folder: Path | str, robot: str | None = None) -> None:
        self.folder = Path(folder)
        data = check_folder(self.folder)
        self.tail = DataJsonTail(data, max_bytes=MAX_DATA_BYTES)
        self.rows = FrameRows(robot_hint=robot, path=data)

    def poll(self, budget_s: float | None = None) -> int:
        """Read what was appended, one chunk of text in memory at a time; returns the
        number of new frames. ``budget_s``: stop after the chunk that spends it, the
        rest left to the next poll (:attr:`behind`); None reads all there is. Raises
        :class:`EpisodeReadError` (unreadable, or over ``MAX_DATA_BYTES``)."""
        added = 0
        deadline = None if budget_s is None else time.monotonic() + budget_s
        with paused_gc():
            while True:
                try:
                    frames = self.tail.poll()
                except OSError as e:
                    raise EpisodeReadError(self.tail.path,
                                           f"cannot be read ({e.strerror or e})") from None
                except TooBig as e:
                    raise EpisodeReadError(self.tail.path, too_big(e.size, e.limit)) from None
                added += self.rows.add(frames)
                if not self.tail.behind or (deadline is not None
                                            and time.monotonic() >= deadline):
                    return added

    @property
    def behind(self) -> bool:
        """The file holds bytes the last poll left unread (its budget was spent)."""
        return self.tail.behind

    @property
    def terminated(self) -> bool:
        return self.tail.terminated

    @property
    def n_frames(self) -> int:
        return len(self.rows.idx)

    def episode(self) -> Episode:
        status = EpisodeState.COMPLETE if self.tail.terminated else EpisodeState.RECORDING
        return _build(self.folder, self.tail.header, self.rows, status, list(self.tail.problems))
