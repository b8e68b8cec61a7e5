"""Checks a LeRobot dataset folder against the documented v3.0 / v2.1 layout.

What LeRobot's loader reads (``LeRobotDatasetMetadata``, ``LeRobotDataset``; v3.0 as
lerobot 0.4 reads it, v2.1 as lerobot 0.3 and the v2.1 -> v3.0 converter read it),
written down independently of the writer so that a writer's omission is caught:

- ``meta/info.json``: ``codebase_version, robot_type, total_episodes, total_frames,
  total_tasks, chunks_size, fps, splits, data_path, video_path, features``; v3.0 also
  ``data_files_size_in_mb, video_files_size_in_mb``; v2.1 also ``total_videos,
  total_chunks``. Every feature has ``dtype``, ``shape`` (a list of positive ints) and
  ``names``; the index features ``timestamp`` (float32) and ``frame_index,
  episode_index, index, task_index`` (int64) exist with shape [1]; a video feature has
  shape [H, W, 3] and an ``info`` whose ``video.fps`` is the dataset's.
- tasks: v3.0 ``meta/tasks.parquet`` (``task_index`` and the task text as its pandas
  index), v2.1 ``meta/tasks.jsonl`` (``task_index, task``); ``total_tasks`` of them.
- episodes: v3.0 ``meta/episodes/*/*.parquet`` with ``episode_index, tasks, length,
  data/chunk_index, data/file_index, dataset_from_index, dataset_to_index,
  meta/episodes/chunk_index, meta/episodes/file_index``, per video key
  ``videos/<key>/chunk_index, file_index, from_timestamp, to_timestamp``, and
  ``stats/<feature>/<min|max|mean|std|count>`` for every feature; v2.1
  ``meta/episodes.jsonl`` (``episode_index, tasks, length``) and
  ``meta/episodes_stats.jsonl`` (``episode_index, stats: {feature: {min, max, mean,
  std, count}}``). Episode indices are 0..E-1 in order, lengths sum to
  ``total_frames``.
- statistics: a vector feature's per-dimension values have its length, a video's are
  (3, 1, 1) nested lists, ``count`` is ``[n]``.
- data: the files the templates name exist and hold the non-video features as
  columns; per episode ``frame_index`` runs 0..length-1, ``timestamp ==
  frame_index / fps`` (within 1e-4 s, LeRobot's tolerance), ``index`` runs over the
  whole dataset; every video file named exists.

:func:`problems` returns what is wrong, in words (empty when nothing is).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

COMMON_INFO = ("codebase_version", "robot_type", "total_episodes", "total_frames",
               "total_tasks", "chunks_size", "fps", "splits", "data_path", "video_path",
               "features")
V30_INFO = ("data_files_size_in_mb", "video_files_size_in_mb")
V21_INFO = ("total_videos", "total_chunks")
INDEX_DTYPES = {"timestamp": "float32", "frame_index": "int64", "episode_index": "int64",
                "index": "int64", "task_index": "int64"}
V30_EPISODE_COLUMNS = ("episode_index", "tasks", "length", "data/chunk_index",
                       "data/file_index", "dataset_from_index", "dataset_to_index",
                       "meta/episodes/chunk_index", "meta/episodes/file_index")
VIDEO_COLUMNS = ("chunk_index", "file_index", "from_timestamp", "to_timestamp")
STAT_NAMES = ("min", "max", "mean", "std", "count")
TOLERANCE_S = 1e-4


def _jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()
            if line.strip()]


def _check_features(info: dict[str, Any], out: list[str]) -> None:
    feats = info.get("features")
    if not isinstance(feats, dict):
        out.append("info.json: features is not an object")
        return
    for key, f in feats.items():
        for field in ("dtype", "shape", "names"):
            if not isinstance(f, dict) or field not in f:
                out.append(f"info.json: feature {key} has no {field}")
        if isinstance(f, dict) and not (isinstance(f.get("shape"), list) and f["shape"]
                                        and all(isinstance(s, int) and s > 0
                                                for s in f["shape"])):
            out.append(f"info.json: feature {key} shape is not a list of positive ints")
    for key, dtype in INDEX_DTYPES.items():
        f = feats.get(key)
        if not isinstance(f, dict) or f.get("dtype") != dtype or f.get("shape") != [1]:
            out.append(f"info.json: feature {key} must be {dtype} of shape [1]")
    for key, f in feats.items():
        if not isinstance(f, dict) or f.get("dtype") != "video":
            continue
        vinfo = f.get("info")
        if not isinstance(vinfo, dict) or vinfo.get("video.fps") != info.get("fps"):
            out.append(f"info.json: video {key} has no info with video.fps = fps")
        shape = f.get("shape")
        if not (isinstance(shape, list) and len(shape) == 3 and shape[2] == 3):
            out.append(f"info.json: video {key} shape is not [H, W, 3]")


def _stat_shape_ok(value: Any, feature: dict[str, Any], stat: str) -> bool:
    arr = np.asarray(value, dtype=np.float64)
    if stat == "count":
        return arr.shape == (1,)
    if feature.get("dtype") in ("video", "image"):
        return arr.shape == (3, 1, 1)
    return arr.shape == (int(feature["shape"][0]),)


def _check_stats(where: str, stats: dict[str, Any], feats: dict[str, Any],
                 out: list[str]) -> None:
    for key, f in feats.items():
        st = stats.get(key)
        if not isinstance(st, dict):
            out.append(f"{where}: no stats of {key}")
            continue
        for stat in STAT_NAMES:
            if stat not in st:
                out.append(f"{where}: stats of {key} lack {stat}")
            elif not _stat_shape_ok(st[stat], f, stat):
                out.append(f"{where}: stats {key}/{stat} have the wrong shape")


def _v30_episodes(root: Path, info: dict[str, Any], out: list[str]) -> list[dict[str, Any]]:
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        out.append("meta/episodes holds no parquet file")
        return []
    rows: list[dict[str, Any]] = []
    for f in files:
        rows += pq.read_table(f).to_pylist()
    feats = info.get("features") or {}
    videos = [k for k, f in feats.items() if isinstance(f, dict) and f.get("dtype") == "video"]
    need = list(V30_EPISODE_COLUMNS) + [f"videos/{k}/{c}" for k in videos
                                         for c in VIDEO_COLUMNS]
    for i, row in enumerate(rows):
        missing = [c for c in need if c not in row]
        if missing:
            out.append(f"meta/episodes row {i} lacks {', '.join(missing)}")
            continue
        stats: dict[str, dict[str, Any]] = {}
        for col, value in row.items():
            if col.startswith("stats/"):
                feature, _, stat = col[len("stats/"):].rpartition("/")
                stats.setdefault(feature, {})[stat] = value
        _check_stats(f"meta/episodes row {i}", stats, feats, out)
    return rows


def _v21_episodes(root: Path, info: dict[str, Any], out: list[str]) -> list[dict[str, Any]]:
    path, spath = root / "meta" / "episodes.jsonl", root / "meta" / "episodes_stats.jsonl"
    for p in (path, spath):
        if not p.is_file():
            out.append(f"{p.relative_to(root)} is missing")
            return []
    rows = _jsonl(path)
    for i, row in enumerate(rows):
        missing = [c for c in ("episode_index", "tasks", "length") if c not in row]
        if missing:
            out.append(f"meta/episodes.jsonl line {i + 1} lacks {', '.join(missing)}")
    stats = {r.get("episode_index"): r.get("stats") for r in _jsonl(spath)}
    for row in rows:
        st = stats.get(row.get("episode_index"))
        if not isinstance(st, dict):
            out.append(f"meta/episodes_stats.jsonl has no stats of episode "
                       f"{row.get('episode_index')}")
        else:
            _check_stats(f"episodes_stats.jsonl episode {row.get('episode_index')}", st,
                         info.get("features") or {}, out)
    return rows


def _tasks(root: Path, v3: bool, out: list[str]) -> int:
    if v3:
        import pyarrow.parquet as pq

        path = root / "meta" / "tasks.parquet"
        if not path.is_file():
            out.append("meta/tasks.parquet is missing")
            return 0
        table = pq.read_table(path)
        meta = json.loads((table.schema.metadata or {}).get(b"pandas", b"{}"))
        if "task_index" not in table.column_names or not meta.get("index_columns"):
            out.append("meta/tasks.parquet needs task_index and the task text as its index")
        return int(table.num_rows)
    path = root / "meta" / "tasks.jsonl"
    if not path.is_file():
        out.append("meta/tasks.jsonl is missing")
        return 0
    rows = _jsonl(path)
    if any("task_index" not in r or "task" not in r for r in rows):
        out.append("meta/tasks.jsonl: every line needs task_index and task")
    return len(rows)


def _check_data(root: Path, info: dict[str, Any], rows: list[dict[str, Any]], v3: bool,
                out: list[str]) -> None:
    import pyarrow.parquet as pq

    feats = info.get("features") or {}
    columns = [k for k, f in feats.items() if isinstance(f, dict) and f.get("dtype") != "video"]
    videos = [k for k, f in feats.items() if isinstance(f, dict) and f.get("dtype") == "video"]
    fps = float(info.get("fps") or 0)
    chunks = int(info.get("chunks_size") or 1000)
    tables: dict[Path, Any] = {}
    index = 0
    for e, row in enumerate(rows):
        if row.get("episode_index") != e:
            out.append(f"episode {e} of the list has episode_index {row.get('episode_index')}")
            return
        try:
            if v3:
                keys = {"chunk_index": row["data/chunk_index"],
                        "file_index": row["data/file_index"]}
                vpaths = [info["video_path"].format(video_key=k,
                                                    chunk_index=row[f"videos/{k}/chunk_index"],
                                                    file_index=row[f"videos/{k}/file_index"])
                          for k in videos]
            else:
                keys = {"episode_chunk": e // chunks, "episode_index": e}
                vpaths = [info["video_path"].format(video_key=k, **keys) for k in videos]
            path = root / str(info["data_path"]).format(**keys)
        except (KeyError, ValueError, AttributeError) as exc:
            out.append(f"episode {e}: path template cannot be filled ({exc})")
            return
        for vp in vpaths:
            if not (root / vp).is_file():
                out.append(f"episode {e}: video {vp} is missing")
        if not path.is_file():
            out.append(f"episode {e}: data file {path.relative_to(root)} is missing")
            return
        if path not in tables:
            tables[path] = pq.read_table(path)
        table = tables[path]
        absent = [c for c in columns if c not in table.column_names]
        if absent:
            out.append(f"{path.relative_to(root)} lacks columns {', '.join(absent)}")
            return
        ep = table.filter(np.asarray(table["episode_index"].to_numpy() == e))
        n = int(row.get("length") or 0)
        fi = ep["frame_index"].to_numpy()
        ts = ep["timestamp"].to_numpy().astype(np.float64)
        idx = ep["index"].to_numpy()
        if ep.num_rows != n or not np.array_equal(fi, np.arange(n)):
            out.append(f"episode {e}: {ep.num_rows} rows for length {n}, or frame_index not "
                       "0..length-1")
        elif np.abs(ts - fi / fps).max() > TOLERANCE_S:
            out.append(f"episode {e}: timestamp is not frame_index / fps")
        elif not np.array_equal(idx, np.arange(index, index + n)):
            out.append(f"episode {e}: index does not continue the dataset's")
        index += n


def problems(root: Path | str) -> list[str]:
    """What is wrong with the dataset at ``root`` (module docstring); [] if nothing."""
    root = Path(root)
    out: list[str] = []
    try:
        info = json.loads((root / "meta" / "info.json").read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        return [f"meta/info.json cannot be read ({e})"]
    version = info.get("codebase_version")
    if version not in ("v3.0", "v2.1"):
        return [f"info.json: codebase_version {version!r} is neither v3.0 nor v2.1"]
    v3 = version == "v3.0"
    for key in COMMON_INFO + (V30_INFO if v3 else V21_INFO):
        if key not in info:
            out.append(f"info.json lacks {key}")
    if out:
        return out
    _check_features(info, out)
    n_tasks = _tasks(root, v3, out)
    if n_tasks != info["total_tasks"]:
        out.append(f"{n_tasks} tasks for total_tasks {info['total_tasks']}")
    rows = (_v30_episodes if v3 else _v21_episodes)(root, info, out)
    if len(rows) != info["total_episodes"]:
        out.append(f"{len(rows)} episodes listed for total_episodes {info['total_episodes']}")
    if sum(int(r.get("length") or 0) for r in rows) != info["total_frames"]:
        out.append("episode lengths do not add up to total_frames")
    if v3 and not (root / "meta" / "stats.json").is_file():
        out.append("meta/stats.json is missing")
    if not out:
        _check_data(root, info, rows, v3, out)
    return out
