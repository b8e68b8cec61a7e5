"""Reader of LeRobot datasets (v2.1 and v3.0) with pyarrow, json and PyAV only.

Contract:

- :class:`LeRobotDataset` reads the metadata only (``meta/info.json``, the episode list
  from ``meta/episodes.jsonl`` or ``meta/episodes/*/*.parquet``, the task list from
  ``meta/tasks.jsonl`` or ``meta/tasks.parquet``); iterating it yields lazy
  :class:`LeRobotEpisode` handles, so a large dataset is never loaded at once.
- ``LeRobotEpisode.load()`` reads one episode's rows (v3.0: the rows of its
  ``episode_index`` in a file shared by several episodes) into an :class:`Episode`:
  id ``episode_000007``, ``t = timestamp - timestamp[0]`` (timestamps restart per
  episode), ``state`` from ``observation.state`` and ``command`` from ``action``,
  mapped onto a robot profile by ``lerobot_meta.map_joints`` (G1 conversions by name or
  length, anything else onto a generic profile), status ``complete``.
- Videos are probed (packets demuxed, one frame decoded) but not decoded: each camera
  becomes a lazy ``VideoFrames``. A missing video gives the warning "video <key> missing
  for episode <i>: telemetry only" and no frame source; an undecodable one a warning too.
- Every failure to read an episode raises :class:`EpisodeReadError` naming the file.
- ``read_soon`` (``LeRobotEpisode.load_soon``) reads in two steps for a batch: with a
  pool of one thread, the videos' first frames are decoded there (FFmpeg, outside
  Python's lock) while the caller goes on; the Episode, its warnings and its errors
  are those of ``load()``.
- The ``data_path`` and ``video_path`` templates of ``meta/info.json`` are checked when
  the dataset is opened (``lerobot_meta.check_template``: the documented fields, small
  integer formats, paths inside the dataset folder); one the reader refuses makes the
  dataset unreadable, with a one-line error naming ``meta/info.json``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np

from dqaf_tui.episode import PLAUSIBLE_FPS, Episode, EpisodeState, SourceFormat, plausible_fps
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.lerobot_meta import (
    EpisodeMeta,
    JointMapping,
    TemplateError,
    columns_for,
    episode_rows,
    feature_names,
    map_joints,
    matrix,
    read_tasks,
    read_v2_episodes,
    read_v3_episodes,
)
from dqaf_tui.sources.parquet_columns import read_columns
from dqaf_tui.sources.video import VideoFrames, VideoProbeError, check_decodes, demux_video

if TYPE_CHECKING:
    from concurrent.futures import Executor, Future

INFO_FILE = Path("meta") / "info.json"
STATE_KEY = "observation.state"
ACTION_KEY = "action"
T = TypeVar("T")
#: The columns an episode is read from (those present).
_COLUMNS = (STATE_KEY, ACTION_KEY, "timestamp", "frame_index", "episode_index", "task_index")


class LeRobotDataset:
    """The metadata of one dataset; ``iter(dataset)`` yields lazy episode handles.

    Raises :class:`EpisodeReadError` when ``meta/info.json`` or the episode list is
    missing or malformed.
    """

    def __init__(self, root: Path | str, robot_hint: str | None = None,
                 probe_videos: bool = True) -> None:
        self.root = Path(root)
        self.robot_hint = robot_hint
        self.probe_videos = probe_videos
        info_path = self.root / INFO_FILE
        try:
            info = json.loads(info_path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise EpisodeReadError(self.root, "is not a LeRobot dataset (no meta/info.json)") \
                from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
            raise EpisodeReadError(info_path, f"cannot be read ({e})") from None
        if not isinstance(info, dict) or not isinstance(info.get("features"), dict):
            raise EpisodeReadError(info_path, "has no 'features' object")
        self.info: dict[str, Any] = info
        self.version = str(info.get("codebase_version", ""))
        self.is_v3 = self.version.startswith("v3")
        fps = info.get("fps")
        self.fps_warning: str | None = None
        if plausible_fps(fps):
            self.fps = float(fps)
        else:
            self.fps = 30.0
            self.fps_warning = (f"meta/info.json fps missing, invalid or implausible "
                                f"({fps!r}; a rate lies in {PLAUSIBLE_FPS[0]:g}-"
                                f"{PLAUSIBLE_FPS[1]:g} Hz): 30 Hz assumed")
        self.robot_type = str(info.get("robot_type") or "")
        self.features: dict[str, Any] = info["features"]
        self.video_keys = [k for k, v in self.features.items()
                           if isinstance(v, dict) and v.get("dtype") == "video"]
        self._table_cache: tuple[Path, Any] | None = None
        self._mappings: dict[int, JointMapping] = {}
        try:
            self._task_names = read_tasks(self.root)
            self._episodes = (read_v3_episodes if self.is_v3 else read_v2_episodes)(
                self.root, info, self.video_keys)
        except EpisodeReadError:
            raise
        except TemplateError as e:
            raise EpisodeReadError(info_path, str(e)) from None
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise EpisodeReadError(self.root / "meta", f"episode list unreadable ({e})") \
                from None

    # --- episodes -------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._episodes)

    def __iter__(self) -> Iterator[LeRobotEpisode]:
        return (LeRobotEpisode(self, m) for m in self._episodes)

    def handles(self) -> list[LeRobotEpisode]:
        """Every episode of the dataset, in index order (nothing read yet)."""
        return list(self)

    def episode(self, index: int) -> LeRobotEpisode:
        """The handle of episode ``index``; KeyError if the dataset has none."""
        for m in self._episodes:
            if m.index == index:
                return LeRobotEpisode(self, m)
        raise KeyError(f"no episode {index} in {self.root}")

    def _file_rows(self, meta: EpisodeMeta) -> Any:
        """The pyarrow table of the columns the episode needs of its data file, read
        through pyarrow's Parquet reader (``parquet_columns``: the table of
        ``ParquetFile.read``, without loading ``pyarrow.parquet``'s filesystem layer;
        ``pq.read_table`` would load pyarrow's dataset and compute modules too, a tenth
        of a second, for one file), in the calling thread and without pre-buffering (an
        episode's few columns of a local file gain nothing from pyarrow's thread pools,
        and on a busy machine each hand-over to them waits for a CPU)."""
        path = meta.data_file
        if not path.is_file():
            raise EpisodeReadError(path, f"data file of episode {meta.index} is missing")
        if self._table_cache is not None and self._table_cache[0] == path:
            return self._table_cache[1]
        table = read_columns(path, _COLUMNS)
        if self.is_v3:
            self._table_cache = (path, table)
        return table

    def read(self, meta: EpisodeMeta) -> Episode:
        """Read one episode (see the module docstring)."""
        return self.read_soon(meta)()

    def read_soon(self, meta: EpisodeMeta, checks: Executor | None = None,
                  ) -> Callable[[], Episode]:
        """:meth:`read` in two steps: what is read now, and a callable that gives the
        Episode. Without ``checks`` everything is read now, in :meth:`read`'s order.
        With ``checks`` (a pool of one thread), the rows are read and the videos
        demuxed now, each video's first frame is decoded there meanwhile
        (``video.check_decodes``: FFmpeg, outside Python's lock), and the callable
        waits for it. Either way the same Episode, its warnings in the same order, and
        the same errors (an :class:`EpisodeReadError`, raised here or by the callable).
        """
        if checks is None:
            episode = self._guarded(meta, lambda: self._episode(
                meta, self._file_rows(meta),
                lambda: [self._video(meta, key, None) for key in self.video_keys]))
            return lambda: episode
        ahead = checks

        def start() -> Callable[[], Episode]:
            rows = self._file_rows(meta)
            videos = [self._video(meta, key, ahead) for key in self.video_keys]
            return lambda: self._episode(meta, rows, lambda: videos)

        finish = self._guarded(meta, start)
        return lambda: self._guarded(meta, finish)

    def _guarded(self, meta: EpisodeMeta, step: Callable[[], T]) -> T:
        try:
            return step()
        except EpisodeReadError:
            raise
        except (OSError, ValueError, KeyError, TypeError, IndexError) as e:
            raise EpisodeReadError(meta.data_file, f"episode {meta.index} cannot be read "
                                                   f"({type(e).__name__}: {e})") from None

    def _episode(self, meta: EpisodeMeta, table: Any, videos: Callable[[], list[_Video]],
                 ) -> Episode:
        """The Episode of the data file's ``table``; ``videos`` (demuxed when called, or
        before) after the rows are checked."""
        if "episode_index" in table.column_names:
            table = episode_rows(table, meta.index)
        if table.num_rows == 0:
            raise EpisodeReadError(meta.data_file, f"holds no rows of episode {meta.index}")
        for key in (STATE_KEY, ACTION_KEY):
            if key not in table.column_names:
                raise EpisodeReadError(meta.data_file, f"has no '{key}' column")
        warnings: list[str] = [self.fps_warning] if self.fps_warning else []
        if "frame_index" in table.column_names:
            fi = table["frame_index"].to_numpy()
            if (np.diff(fi) < 0).any():
                table = table.take(np.argsort(fi, kind="stable"))
        state_raw = matrix(table[STATE_KEY], STATE_KEY)
        action_raw = matrix(table[ACTION_KEY], ACTION_KEY)
        mapping = self._state_mapping(state_raw.shape[1])
        action_cols = self._action_columns(mapping, action_raw.shape[1], state_raw.shape[1],
                                           warnings)
        t = self._times(table, warnings)
        n = len(t)
        if meta.length is not None and meta.length != n:
            warnings.append(f"episode list says {meta.length} frames, the data has {n}")
        task = self._task_text(meta, table)
        frames: dict[str, VideoFrames] = {}
        for video in videos():  # their warnings in camera order, after the others
            src = video(warnings, n)
            if src is not None:
                frames[src.camera] = src
        command = np.full((n, mapping.profile.dim), np.nan)
        ok = action_cols >= 0
        command[:, ok] = action_raw[:, action_cols[ok]]
        ep = Episode(id=f"episode_{meta.index:06d}", path=self.root,
                     source_format=SourceFormat.LEROBOT, robot=mapping.profile, fps=self.fps,
                     t=t, state=mapping.apply(state_raw), command=command,
                     status=EpisodeState.COMPLETE, frames=dict(frames), task_text=task,
                     meta={"episode_index": meta.index, "data_file": str(meta.data_file),
                           "codebase_version": self.version, "robot_type": self.robot_type,
                           "tasks": list(meta.tasks)})
        for w in mapping.warnings + warnings:
            ep.warn(w)
        if not np.isfinite(ep.state).all() or not np.isfinite(ep.command).all():
            ep.warn("NaN or missing values in observation.state or action")
        return ep

    def _state_mapping(self, dim: int) -> JointMapping:
        """The profile of a ``dim``-long state (``map_joints``), chosen once per length:
        it depends on the dataset's names and robot type only."""
        known = self._mappings.get(dim)
        if known is not None:
            return known
        names = feature_names(self.features.get(STATE_KEY))
        try:
            mapping = map_joints(names, dim, self.robot_hint, self.robot_type, STATE_KEY)
        except (ValueError, KeyError) as e:
            raise EpisodeReadError(self.root / INFO_FILE, str(e).strip("\"'")) from None
        self._mappings[dim] = mapping
        return mapping

    def _action_columns(self, mapping: JointMapping, dim: int, state_dim: int,
                        warnings: list[str]) -> np.ndarray:
        """Source column of each profile joint in ``action``: by name, else (same
        length as the state) in the state's order."""
        names = feature_names(self.features.get(ACTION_KEY))
        if names is not None and len(names) == dim:
            cols = columns_for(mapping.profile, names)
            if (cols >= 0).all():
                return cols
        state_names = feature_names(self.features.get(STATE_KEY))
        if dim == state_dim:
            if names is not None and names != state_names:
                warnings.append("action names differ from observation.state names: action "
                                "columns taken in the state's order")
            return mapping.columns
        raise EpisodeReadError(self.root / INFO_FILE, f"action has {dim} values that cannot "
                               f"be mapped onto robot {mapping.profile.name}")

    def _times(self, table: Any, warnings: list[str]) -> np.ndarray:
        n = table.num_rows
        if "timestamp" in table.column_names:
            ts = matrix(table["timestamp"], "timestamp")[:, 0]
            if np.isfinite(ts).all() and (np.diff(ts) > 0).all():
                return ts - ts[0]
            warnings.append("timestamps are not strictly increasing: time taken as "
                            "frame_index / fps")
        else:
            warnings.append("no timestamp column: time taken as frame_index / fps")
        if "frame_index" in table.column_names:
            fi = table["frame_index"].to_numpy().astype(np.float64)
            if (np.diff(fi) > 0).all():
                return (fi - fi[0]) / self.fps
        return np.arange(n, dtype=np.float64) / self.fps

    def _task_text(self, meta: EpisodeMeta, table: Any) -> str | None:
        if meta.tasks:
            return meta.tasks[0]
        if "task_index" in table.column_names and self._task_names:
            first = table["task_index"][0].as_py()
            return self._task_names.get(int(first)) if first is not None else None
        return None

    def _video(self, meta: EpisodeMeta, key: str, checks: Executor | None) -> _Video:
        """Camera ``key`` of the episode: missing, demuxed (its first frame checked now,
        or on ``checks``), or refused; what the episode gets of it, and the warning it
        adds, once the check is done (:data:`_Video`)."""
        camera = key.removeprefix("observation.images.")
        loc = meta.videos.get(key)
        if loc is None or not loc[0].is_file():
            return _warning(f"video {key} missing for episode {meta.index}: telemetry only")
        if not self.probe_videos:
            return _warning(None)
        vinfo = (self.features.get(key) or {}).get("info") or {}
        fps = vinfo.get("video.fps") if isinstance(vinfo, dict) else None
        try:
            src = demux_video(loc[0], camera, loc[1], loc[2],
                              float(fps) if isinstance(fps, int | float) else self.fps)
        except VideoProbeError as e:
            return _warning(_undecodable(meta, key, e))
        check: Future[VideoFrames] | None = None
        refused: VideoProbeError | None = None
        if checks is not None:
            check = checks.submit(check_decodes, src)
        else:
            try:
                check_decodes(src)
            except VideoProbeError as e:
                refused = e

        def video(warnings: list[str], n: int) -> VideoFrames | None:
            error = refused
            if check is not None:
                try:
                    check.result()
                except VideoProbeError as e:
                    error = e
            if error is not None:
                warnings.append(_undecodable(meta, key, error))
                return None
            if len(src) != n:
                warnings.append(f"video {key} of episode {meta.index} has {len(src)} frames "
                                f"for {n} rows")
            return src

        return video


#: One camera of an episode being read: called with the episode's warnings and its
#: number of rows once the rest is read, it adds its own warning (missing,
#: undecodable, frame count) and gives the frames, or None.
_Video = Callable[[list[str], int], "VideoFrames | None"]


def _warning(text: str | None) -> _Video:
    """A camera that adds ``text`` (if any) to the warnings and gives no frames."""

    def video(warnings: list[str], n: int) -> VideoFrames | None:
        if text is not None:
            warnings.append(text)
        return None

    return video


def _undecodable(meta: EpisodeMeta, key: str, e: VideoProbeError) -> str:
    return f"video {key} of episode {meta.index} cannot be decoded ({e}): telemetry only"


@dataclass(frozen=True)
class LeRobotEpisode:
    """A lazy handle on one episode of a dataset; ``load()`` reads it."""

    dataset: LeRobotDataset
    meta: EpisodeMeta

    @property
    def id(self) -> str:
        return f"episode_{self.meta.index:06d}"

    @property
    def index(self) -> int:
        return self.meta.index

    @property
    def path(self) -> Path:
        return self.dataset.root

    def load(self) -> Episode:
        """The Episode; raises :class:`EpisodeReadError`."""
        return self.dataset.read(self.meta)

    def load_soon(self, checks: Executor) -> Callable[[], Episode]:
        """``load()`` in two steps, its videos' first frames decoded on ``checks``
        meanwhile (``LeRobotDataset.read_soon``)."""
        return self.dataset.read_soon(self.meta, checks)


def read_lerobot_dataset(root: Path | str, robot_hint: str | None = None,
                         ) -> Iterator[Episode]:
    """Every episode of a dataset, read one at a time as the iterator advances."""
    for handle in LeRobotDataset(root, robot_hint):
        yield handle.load()


def read_lerobot_episode(root: Path | str, episode_index: int,
                         robot_hint: str | None = None) -> Episode:
    """One episode of a dataset by its ``episode_index``."""
    ds = LeRobotDataset(root, robot_hint)
    try:
        handle = ds.episode(episode_index)
    except KeyError as e:
        raise EpisodeReadError(root, str(e).strip("\"'")) from None
    return handle.load()
