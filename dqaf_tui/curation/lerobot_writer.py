"""Episodes (arrays and lazy camera frames) written as one LeRobot dataset folder.

Contract of :class:`DatasetWriter` (layout in :mod:`.lerobot_layout`):

- ``add(episode, span, task, extra)`` appends rows ``span.start .. span.stop - 1`` of
  ``episode`` as the next episode ``k`` (0, 1, ...): ``observation.state`` /
  ``action`` are its ``state`` / ``command`` columns as float32 (the robot profile's
  joint order), ``timestamp = j / fps`` and ``frame_index = j`` for the ``j``-th kept
  row, ``index`` continues over the dataset, ``task_index`` numbers the task texts in
  order of first use. Every camera of the dataset gets one video frame per row (see
  :mod:`.lerobot_video`). Statistics are those of the rows and images written
  (:mod:`.lerobot_stats`); ``extra`` (the ``dqaf/...`` columns) joins the episode's
  metadata.
- ``finish()`` writes the metadata (``info.json``, tasks, episodes, v3.0 ``stats.json``)
  and returns ``info.json``'s content.

Reproducible: parquet files are written with fixed options (snappy, dictionary
encoding, format 2.6, one row group per episode), JSON with a fixed layout; nothing
depends on the time of the export. The caller checks beforehand that every episode has
the dataset's profile, rate and cameras (:mod:`.lerobot_export`).
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.curation import lerobot_layout as L
from dqaf_tui.curation.lerobot_stats import (
    Stats,
    aggregate,
    downsample,
    image_stats,
    sample_indices,
    vector_stats,
)
from dqaf_tui.curation.lerobot_video import CameraFrames, VideoFile, codec_name, stream_info
from dqaf_tui.curation.trim import Span
from dqaf_tui.episode import Episode

_PARQUET_OPTIONS: dict[str, Any] = {"compression": "snappy", "use_dictionary": True,
                                    "version": "2.6", "write_statistics": True}
_MB = 1024 * 1024


def write_json(path: Path, data: Any, *, sort_keys: bool = False) -> None:
    """JSON as LeRobot writes it (indent 4, UTF-8), with a final newline."""
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=4, ensure_ascii=False, allow_nan=False,
                               sort_keys=sort_keys) + "\n", encoding="utf-8")


def write_jsonl(path: Path, rows: Sequence[Mapping[str, Any]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("".join(json.dumps(r, ensure_ascii=False, allow_nan=False) + "\n"
                            for r in rows), encoding="utf-8")


def write_parquet(path: Path, table: Any) -> None:
    import pyarrow.parquet as pq

    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, path, **_PARQUET_OPTIONS)


@dataclass
class WrittenEpisode:
    """What :meth:`DatasetWriter.add` wrote: the episode's index, rows, and the frames
    of each camera that could not be decoded (the previous image was held)."""

    index: int
    length: int
    undecodable: dict[str, int] = field(default_factory=dict)


@dataclass
class _Slot:
    """The v3.0 file one stream is being written to."""

    chunk: int = 0
    file: int = 0
    bytes: int = 0

    def next(self) -> None:
        self.file += 1
        if self.file == L.CHUNKS_SIZE:
            self.chunk, self.file = self.chunk + 1, 0
        self.bytes = 0


class DatasetWriter:
    """Writes a dataset of ``version`` (``v3.0`` or ``v2.1``) under ``root``, which must
    be an empty or new folder. ``cameras``: name -> (height, width)."""

    def __init__(self, root: Path, version: str, fps: int, joint_names: Sequence[str],
                 cameras: Mapping[str, tuple[int, int]], robot_type: str) -> None:
        import pyarrow as pa

        self.root = Path(root)
        self.version = version
        self.fps = int(fps)
        self.joint_names = list(joint_names)
        self.cameras = {c: cameras[c] for c in sorted(cameras)}
        self.robot_type = robot_type
        self.codec = codec_name() if self.cameras else ""
        dim = len(self.joint_names)
        self.features = L.features(self.joint_names, self.cameras, {})
        meta = {b"huggingface": json.dumps(L.hf_features(self.features)).encode()}
        self.schema = pa.schema([
            pa.field(L.STATE_KEY, pa.list_(pa.float32(), dim)),
            pa.field(L.ACTION_KEY, pa.list_(pa.float32(), dim)),
            pa.field("timestamp", pa.float32()),
            pa.field("frame_index", pa.int64()), pa.field("episode_index", pa.int64()),
            pa.field("index", pa.int64()), pa.field("task_index", pa.int64())], metadata=meta)
        self.tasks: dict[str, int] = {}
        self.episodes: list[dict[str, Any]] = []
        self.episode_stats: list[dict[str, Stats]] = []
        self.total_frames = 0
        self._data = _Slot()
        self._data_writer: Any = None
        self._videos: dict[str, VideoFile] = {}
        self._video_slots = {c: _Slot() for c in self.cameras}
        self._first_video: dict[str, Path] = {}

    # --- one episode ----------------------------------------------------------------

    def add(self, episode: Episode, span: Span, task: str,
            extra: Mapping[str, Any]) -> WrittenEpisode:
        import pyarrow as pa

        k = len(self.episodes)
        n = span.kept
        sl = slice(span.start, span.stop)
        state = np.asarray(episode.state[sl], dtype=np.float32)
        action = np.asarray(episode.command[sl], dtype=np.float32)
        task_index = self.tasks.setdefault(task, len(self.tasks))
        frame_index = np.arange(n, dtype=np.int64)
        columns: dict[str, np.ndarray] = {
            L.STATE_KEY: state, L.ACTION_KEY: action,
            "timestamp": (frame_index / self.fps).astype(np.float32),
            "frame_index": frame_index,
            "episode_index": np.full(n, k, dtype=np.int64),
            "index": np.arange(self.total_frames, self.total_frames + n, dtype=np.int64),
            "task_index": np.full(n, task_index, dtype=np.int64)}
        dim = len(self.joint_names)
        table = pa.table({
            L.STATE_KEY: pa.FixedSizeListArray.from_arrays(pa.array(state.ravel()), dim),
            L.ACTION_KEY: pa.FixedSizeListArray.from_arrays(pa.array(action.ravel()), dim),
            **{c: pa.array(columns[c]) for c in ("timestamp", "frame_index", "episode_index",
                                                  "index", "task_index")}},
            schema=self.schema)
        meta: dict[str, Any] = {"episode_index": k, "tasks": [task], "length": n}
        meta.update(self._write_rows(k, table))
        quantiles = self.version == L.V30
        stats: dict[str, Stats] = {key: vector_stats(columns[key], quantiles)
                                   for key in columns}
        written = WrittenEpisode(k, n)
        times = np.asarray(episode.t[sl], dtype=np.float64)
        for cam in self.cameras:
            info, st, bad = self._write_video(k, cam, episode, times, quantiles)
            meta.update(info)
            stats[L.video_key(cam)] = st
            if bad:
                written.undecodable[cam] = bad
        if self.version == L.V30:
            meta["meta/episodes/chunk_index"] = 0
            meta["meta/episodes/file_index"] = 0
            for key, st in stats.items():
                for name, value in st.items():
                    meta[f"stats/{key}/{name}"] = value
        meta.update(extra)
        self.episodes.append(meta)
        self.episode_stats.append(stats)
        self.total_frames += n
        return written

    def _write_rows(self, k: int, table: Any) -> dict[str, Any]:
        import pyarrow.parquet as pq

        if self.version == L.V21:
            path = self.root / L.V21_DATA_PATH.format(episode_chunk=k // L.CHUNKS_SIZE,
                                                      episode_index=k)
            write_parquet(path, table)
            return {}
        size = table.nbytes
        if self._data_writer is not None and self._data.bytes + size >= L.DATA_FILE_MB * _MB:
            self._data_writer.close()
            self._data_writer = None
            self._data.next()
        if self._data_writer is None:
            path = self.root / L.V30_DATA_PATH.format(chunk_index=self._data.chunk,
                                                      file_index=self._data.file)
            path.parent.mkdir(parents=True, exist_ok=True)
            self._data_writer = pq.ParquetWriter(path, self.schema, **_PARQUET_OPTIONS)
        self._data_writer.write_table(table)
        self._data.bytes += size
        return {"data/chunk_index": self._data.chunk, "data/file_index": self._data.file,
                "dataset_from_index": self.total_frames,
                "dataset_to_index": self.total_frames + table.num_rows}

    def _video_file(self, k: int, cam: str) -> VideoFile:
        h, w = self.cameras[cam]
        key = L.video_key(cam)
        if self.version == L.V21:
            path = self.root / L.V21_VIDEO_PATH.format(episode_chunk=k // L.CHUNKS_SIZE,
                                                       video_key=key, episode_index=k)
            return VideoFile(path, self.fps, w, h, self.codec).open()
        slot = self._video_slots[cam]
        current = self._videos.get(cam)
        if current is not None and current.bytes >= L.VIDEO_FILE_MB * _MB:
            current.close()
            del self._videos[cam]
            slot.next()
        if cam not in self._videos:
            path = self.root / L.V30_VIDEO_PATH.format(video_key=key, chunk_index=slot.chunk,
                                                       file_index=slot.file)
            self._videos[cam] = VideoFile(path, self.fps, w, h, self.codec).open()
        return self._videos[cam]

    def _write_video(self, k: int, cam: str, episode: Episode, times: np.ndarray,
                     quantiles: bool) -> tuple[dict[str, Any], Stats, int]:
        """Encode one camera of episode ``k``: its metadata columns, statistics and the
        number of frames that could not be decoded."""
        video = self._video_file(k, cam)
        self._first_video.setdefault(cam, video.path)
        frames = CameraFrames(episode.frames[cam])
        wanted = set(sample_indices(len(times)))
        samples: list[np.ndarray] = []
        first = video.frames
        held: np.ndarray | None = None
        bad = 0
        try:
            for j, t in enumerate(times):
                img = frames.bgr_at(float(t))
                if img is None:
                    bad += 1
                    img = held if held is not None else np.zeros(
                        (video.height, video.width, 3), dtype=np.uint8)
                held = img
                video.add(img)
                if j in wanted:
                    samples.append(downsample(np.ascontiguousarray(img[:, :, ::-1])))
        finally:
            frames.close()
        key = L.video_key(cam)
        stats = image_stats(samples, quantiles)
        if self.version == L.V21:
            video.close()
            return {}, stats, bad
        slot = self._video_slots[cam]
        return ({f"videos/{key}/chunk_index": slot.chunk, f"videos/{key}/file_index": slot.file,
                 f"videos/{key}/from_timestamp": first / self.fps,
                 f"videos/{key}/to_timestamp": video.frames / self.fps}, stats, bad)

    # --- the metadata ---------------------------------------------------------------

    def finish(self) -> dict[str, Any]:
        """Close every file and write the metadata; returns ``info.json``'s content."""
        if self._data_writer is not None:
            self._data_writer.close()
            self._data_writer = None
        for v in self._videos.values():
            v.close()
        self._videos.clear()
        infos = {cam: stream_info(p) for cam, p in self._first_video.items()}
        self.features = L.features(self.joint_names, self.cameras, infos)
        info = L.info_json(self.version, self.fps, self.robot_type, self.features,
                           len(self.episodes), self.total_frames, len(self.tasks))
        write_json(self.root / L.INFO_PATH, info)
        if self.version == L.V30:
            self._finish_v30()
        else:
            self._finish_v21()
        return info

    def _finish_v30(self) -> None:
        import pyarrow as pa

        tasks = sorted(self.tasks.items(), key=lambda kv: kv[1])
        pandas_meta = {
            "index_columns": ["task"],
            "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode",
                                "numpy_type": "object", "metadata": {"encoding": "UTF-8"}}],
            "columns": [{"name": "task_index", "field_name": "task_index",
                         "pandas_type": "int64", "numpy_type": "int64", "metadata": None},
                        {"name": "task", "field_name": "task", "pandas_type": "unicode",
                         "numpy_type": "object", "metadata": None}],
            "creator": {"library": "pyarrow", "version": pa.__version__},
            "pandas_version": "2.2.3"}
        schema = pa.schema([pa.field("task_index", pa.int64()), pa.field("task", pa.string())],
                           metadata={b"pandas": json.dumps(pandas_meta).encode()})
        write_parquet(self.root / L.V30_TASKS_PATH, pa.table(
            {"task_index": [i for _, i in tasks], "task": [t for t, _ in tasks]}, schema=schema))
        if self.episodes:
            write_parquet(self.root / L.V30_EPISODES_PATH.format(chunk_index=0, file_index=0),
                          _episodes_table(self.episodes))
        write_json(self.root / L.STATS_PATH, aggregate(self.episode_stats) if
                   self.episode_stats else {}, sort_keys=True)

    def _finish_v21(self) -> None:
        tasks = sorted(self.tasks.items(), key=lambda kv: kv[1])
        write_jsonl(self.root / L.V21_TASKS_PATH,
                    [{"task_index": i, "task": t} for t, i in tasks])
        write_jsonl(self.root / L.V21_EPISODES_PATH, self.episodes)
        write_jsonl(self.root / L.V21_EPISODES_STATS_PATH,
                    [{"episode_index": m["episode_index"], "stats": st}
                     for m, st in zip(self.episodes, self.episode_stats, strict=True)])


_DQAF_TYPES = {"dqaf/source_key": "string", "dqaf/score": "float64",
               "dqaf/telemetry_score": "float64", "dqaf/verdict": "string",
               "dqaf/decision": "string", "dqaf/assessment_id": "int64",
               "dqaf/cut_start_s": "float64", "dqaf/cut_end_s": "float64"}


def _episodes_table(rows: Sequence[Mapping[str, Any]]) -> Any:
    """The v3.0 episode metadata table: one row per episode, the columns of the first
    row in its order, types fixed for the columns that may be null."""
    import pyarrow as pa

    names = list(rows[0])
    arrays = []
    for name in names:
        values = [r.get(name) for r in rows]
        typ = _DQAF_TYPES.get(name)
        if typ is None and name == "tasks":
            typ_pa: Any = pa.list_(pa.string())
        elif typ is None and name.endswith("_timestamp"):
            typ_pa = pa.float64()
        else:
            typ_pa = None if typ is None else pa.type_for_alias(typ)
        arrays.append(pa.array(values, type=typ_pa))
    return pa.table(dict(zip(names, arrays, strict=True)))
