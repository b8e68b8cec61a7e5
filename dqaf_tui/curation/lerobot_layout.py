"""The LeRobot dataset layouts v3.0 and v2.1: paths, features and ``meta/info.json``.

As LeRobot writes them (``lerobot/datasets/utils.py``, ``lerobot_dataset.py``; v3.0 as
in lerobot 0.4, v2.1 as in lerobot 0.3):

- v3.0: many episodes per file: ``data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet``,
  ``videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4``, episode
  metadata (with statistics) in ``meta/episodes/chunk-000/file-000.parquet``, tasks in
  ``meta/tasks.parquet`` (pandas index = task text, column ``task_index``), the
  statistics of the whole dataset in ``meta/stats.json``. A file is closed once it
  holds ``data_files_size_in_mb`` (100) / ``video_files_size_in_mb`` (200); a chunk
  holds ``chunks_size`` (1000) files.
- v2.1: one file per episode:
  ``data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet``,
  ``videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4``
  (chunk = episode_index // chunks_size), ``meta/episodes.jsonl``,
  ``meta/episodes_stats.jsonl``, ``meta/tasks.jsonl``.

Features: ``observation.state`` and ``action`` (float32, shape (D,), names = the robot
profile's joint names), ``observation.images.<camera>`` (dtype ``video``, shape
(H, W, 3), names ``height, width, channels``, with the stream's ``info``), then the five
index columns ``timestamp`` (float32), ``frame_index``, ``episode_index``, ``index``,
``task_index`` (int64), each of shape (1,) and no names.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

V30 = "v3.0"
V21 = "v2.1"
VERSIONS = {"3.0": V30, "2.1": V21}

CHUNKS_SIZE = 1000
DATA_FILE_MB = 100
VIDEO_FILE_MB = 200

V30_DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
V30_VIDEO_PATH = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
V30_EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
V30_TASKS_PATH = "meta/tasks.parquet"
STATS_PATH = "meta/stats.json"
V21_DATA_PATH = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
V21_VIDEO_PATH = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
V21_EPISODES_PATH = "meta/episodes.jsonl"
V21_EPISODES_STATS_PATH = "meta/episodes_stats.jsonl"
V21_TASKS_PATH = "meta/tasks.jsonl"
INFO_PATH = "meta/info.json"
MANIFEST_PATH = "meta/dqaf_manifest.json"

STATE_KEY = "observation.state"
ACTION_KEY = "action"
IMAGE_PREFIX = "observation.images."
INDEX_FEATURES: dict[str, dict[str, Any]] = {
    "timestamp": {"dtype": "float32", "shape": [1], "names": None},
    "frame_index": {"dtype": "int64", "shape": [1], "names": None},
    "episode_index": {"dtype": "int64", "shape": [1], "names": None},
    "index": {"dtype": "int64", "shape": [1], "names": None},
    "task_index": {"dtype": "int64", "shape": [1], "names": None},
}
#: The episode metadata columns added to LeRobot's, one per assessed episode.
DQAF_COLUMNS = ("dqaf/source_key", "dqaf/score", "dqaf/telemetry_score", "dqaf/verdict",
                "dqaf/decision", "dqaf/assessment_id", "dqaf/cut_start_s", "dqaf/cut_end_s")


def video_key(camera: str) -> str:
    return IMAGE_PREFIX + camera


def features(joint_names: Sequence[str], cameras: Mapping[str, tuple[int, int]],
             video_info: Mapping[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The ``features`` of ``info.json``: state, action, one video per camera (``cameras``:
    name -> (height, width); ``video_info``: name -> the stream's ``info``), index columns."""
    names = list(joint_names)
    out: dict[str, dict[str, Any]] = {
        STATE_KEY: {"dtype": "float32", "shape": [len(names)], "names": names},
        ACTION_KEY: {"dtype": "float32", "shape": [len(names)], "names": names},
    }
    for cam in sorted(cameras):
        h, w = cameras[cam]
        out[video_key(cam)] = {"dtype": "video", "shape": [h, w, 3],
                               "names": ["height", "width", "channels"],
                               "info": dict(video_info.get(cam, {}))}
    for k, v in INDEX_FEATURES.items():
        out[k] = dict(v)
    return out


def info_json(version: str, fps: int, robot_type: str, feats: dict[str, dict[str, Any]],
              total_episodes: int, total_frames: int, total_tasks: int) -> dict[str, Any]:
    """``meta/info.json`` of a finished dataset (fields in LeRobot's order)."""
    has_video = any(f.get("dtype") == "video" for f in feats.values())
    n_videos = sum(1 for f in feats.values() if f.get("dtype") == "video")
    info: dict[str, Any] = {"codebase_version": version, "robot_type": robot_type,
                            "total_episodes": total_episodes, "total_frames": total_frames,
                            "total_tasks": total_tasks}
    if version == V30:
        info.update({"chunks_size": CHUNKS_SIZE, "data_files_size_in_mb": DATA_FILE_MB,
                     "video_files_size_in_mb": VIDEO_FILE_MB, "fps": fps,
                     "splits": {"train": f"0:{total_episodes}"},
                     "data_path": V30_DATA_PATH,
                     "video_path": V30_VIDEO_PATH if has_video else None})
    else:
        chunks = -(-total_episodes // CHUNKS_SIZE) if total_episodes else 0
        info.update({"total_videos": total_episodes * n_videos, "total_chunks": chunks,
                     "chunks_size": CHUNKS_SIZE, "fps": fps,
                     "splits": {"train": f"0:{total_episodes}"},
                     "data_path": V21_DATA_PATH,
                     "video_path": V21_VIDEO_PATH if has_video else None})
    info["features"] = feats
    return info


def hf_features(feats: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The Hugging Face ``datasets`` features of the data parquet files (the
    ``huggingface`` schema metadata LeRobot's files carry): fixed-length sequences for
    vectors, values for the index columns; videos are not in the parquet files."""
    out: dict[str, Any] = {}
    for key, f in feats.items():
        if f["dtype"] == "video":
            continue
        value = {"dtype": f["dtype"], "_type": "Value"}
        out[key] = value if list(f["shape"]) == [1] else {
            "feature": value, "length": int(f["shape"][0]), "_type": "Sequence"}
    return {"info": {"features": out}}
