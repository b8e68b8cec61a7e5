"""Writers of fixture recordings with the real libraries of each format.

- LeRobot datasets v2.1 / v3.0: ``pyarrow.parquet`` for data and metadata, PyAV for
  the videos. Every fixture image shows its frame number as 16 black/white blocks
  (:func:`code_image`, read back by :func:`read_code`), so a test can tell which frame
  a reader returned, through lossy compression;
- MCAP: ``mcap_ros2.writer.Writer`` (CDR, ``sensor_msgs/msg/...``) and
  ``mcap.writer.Writer`` (JSON channels, ``foxglove.CompressedImage``);
- xr_teleoperate folders: ``dqaf_tui.simulate.recorder.RecorderWriter``.
"""

from __future__ import annotations

import base64
import json
from collections.abc import Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Literal

import numpy as np

from dqaf_tui.robots import BodyPart, RobotProfile, get_profile
from dqaf_tui.simulate.recorder import RecorderWriter

G1_INSPIRE = get_profile("g1_inspire")
SO101_NAMES = ["shoulder_pan.pos", "shoulder_lift.pos", "elbow_flex.pos", "wrist_flex.pos",
               "wrist_roll.pos", "gripper.pos"]
VIDEO_KEY = "observation.images.cam_high"
T0_NS = 1_760_000_000_123_456_789
NameShape = Literal["list", "nested", "motors", "none"]


@dataclass
class FixtureEpisode:
    """One episode's arrays in a profile's column layout (or any layout for generic)."""

    state: np.ndarray
    command: np.ndarray
    fps: float = 30.0
    task: str = "Pick up the can on the table."

    @property
    def n(self) -> int:
        return len(self.state)

    @property
    def t(self) -> np.ndarray:
        return np.arange(self.n, dtype=np.float64) / self.fps


def synthetic_episode(n: int = 60, dim: int = G1_INSPIRE.dim, fps: float = 30.0,
                      seed: int = 0, task: str = "Pick up the can on the table.",
                      ) -> FixtureEpisode:
    """Smooth random joint trajectories in [0.05, 0.95] (inside every G1 limit used)."""
    rng = np.random.default_rng(seed)
    base = rng.uniform(0.2, 0.8, dim)
    walk = np.cumsum(rng.normal(0, 0.01, (n, dim)), axis=0)
    state = np.clip(base + walk, 0.05, 0.95)
    command = np.clip(state + rng.normal(0, 0.02, (n, dim)), 0.05, 0.95)
    return FixtureEpisode(state, command, fps, task)


def frame_number(episode: int, frame: int) -> int:
    """The number shown by frame ``frame`` of fixture episode ``episode``."""
    return 1000 * episode + frame


def code_image(number: int, size: tuple[int, int] = (64, 48)) -> np.ndarray:
    """A BGR image showing the 16 bits of ``number`` as two rows of 8 blocks."""
    w, h = size
    img = np.full((h, w, 3), 16, dtype=np.uint8)
    for bit in range(16):
        if number >> bit & 1:
            r, c = divmod(bit, 8)
            img[r * h // 2:(r + 1) * h // 2, c * w // 8:(c + 1) * w // 8] = 235
    return img


def read_code(img: np.ndarray) -> int:
    """The number :func:`code_image` drew, read from a (possibly resized) image."""
    h, w = img.shape[:2]
    gray = img.astype(np.float64).mean(axis=2)
    number = 0
    for bit in range(16):
        r, c = divmod(bit, 8)
        block = gray[r * h // 2 + h // 8:(r + 1) * h // 2 - h // 8,
                     c * w // 8 + w // 32:(c + 1) * w // 8 - w // 32]
        number |= int(block.mean() > 128) << bit
    return number


# --- xr_teleoperate --------------------------------------------------------------------

_XR_KEYS = {BodyPart.LEFT_ARM: "left_arm", BodyPart.RIGHT_ARM: "right_arm",
            BodyPart.LEFT_HAND: "left_ee", BodyPart.RIGHT_HAND: "right_ee"}


def write_xr_episode(folder: Path, ep: FixtureEpisode, profile: RobotProfile = G1_INSPIRE,
                     ) -> Path:
    """An xr_teleoperate episode folder written the way the recorder writes it."""
    w = RecorderWriter(folder, fps=ep.fps, text={"goal": ep.task, "desc": "", "steps": ""})
    w.create()
    sl = profile.slices()
    for i in range(ep.n):
        w.add({_XR_KEYS[p]: ep.state[i, s].tolist() for p, s in sl.items()},
              {_XR_KEYS[p]: ep.command[i, s].tolist() for p, s in sl.items()})
    w.finish()
    return folder


# --- video -----------------------------------------------------------------------------

def write_video(path: Path, numbers: Sequence[int], fps: float = 30.0, codec: str = "libx264",
                size: tuple[int, int] = (64, 48), gop: int = 5, faststart: bool = False,
                ) -> Path:
    """An MP4 whose frame ``i`` is ``code_image(numbers[i])`` (keyframe every ``gop``
    frames, B-frames on, so packets come in decode order)."""
    import av

    path.parent.mkdir(parents=True, exist_ok=True)
    options = {"movflags": "faststart"} if faststart else {}
    with av.open(str(path), "w", options=options) as out:
        stream = out.add_stream(codec, rate=Fraction(round(float(fps)), 1))
        stream.width, stream.height = size
        stream.pix_fmt = "yuv420p"
        stream.codec_context.gop_size = gop
        for i, number in enumerate(numbers):
            frame = av.VideoFrame.from_ndarray(code_image(number, size), format="bgr24")
            frame.pts = i
            for packet in stream.encode(frame):
                out.mux(packet)
        for packet in stream.encode(None):
            out.mux(packet)
    return path


def remux(src: Path, dst: Path, **options: str) -> Path:
    """``src``'s first video stream copied packet by packet into a new MP4 ``dst``
    (``options`` for the muxer, e.g. ``movflags="faststart"``: the index first)."""
    import av

    with av.open(str(src)) as i, av.open(str(dst), "w", options=options) as o:
        ist = i.streams.video[0]
        ost = o.add_stream_from_template(ist, opaque=True)
        for packet in i.demux(ist):
            if packet.dts is not None:
                packet.stream = ost
                o.mux(packet)
    return dst


def cut_media_data(path: Path) -> Path:
    """Drop the ``mdat`` atom of a faststart MP4: the file still opens and announces its
    frames in the header, but holds none (a half-copied video)."""
    import struct

    data = path.read_bytes()
    pos = 0
    while pos + 8 <= len(data):
        size, kind = struct.unpack(">I4s", data[pos:pos + 8])
        if kind == b"mdat":
            path.write_bytes(data[:pos])
            return path
        pos += size
    raise ValueError(f"{path} has no mdat atom")


# --- LeRobot ---------------------------------------------------------------------------

def _shaped(names: list[str] | None, shape: NameShape) -> object:
    if names is None or shape == "none":
        return None
    return {"list": names, "nested": [names], "motors": {"motors": names}}[shape]


def _vector(values: np.ndarray, variable: bool) -> object:
    import pyarrow as pa

    flat = pa.array(values.astype(np.float32).ravel(), type=pa.float32())
    if variable:
        offsets = pa.array(np.arange(0, values.size + 1, values.shape[1]), type=pa.int32())
        return pa.ListArray.from_arrays(offsets, flat)
    return pa.FixedSizeListArray.from_arrays(flat, values.shape[1])


def write_lerobot(root: Path, episodes: Sequence[FixtureEpisode], *,
                  version: Literal["v2.1", "v3.0"] = "v2.1",
                  names: list[str] | None = None, names_shape: NameShape = "nested",
                  robot_type: str = "Unitree_G1_Inspire",
                  video_episodes: Sequence[int] = (), per_file: int = 2,
                  column_order: Sequence[int] | None = None, variable_lists: bool = False,
                  tasks_in_episodes: bool = True) -> Path:
    """A LeRobot dataset of ``episodes`` (indices 0..). ``column_order`` permutes the
    stored columns (and their names), ``video_episodes`` get a video of ``VIDEO_KEY``;
    v3.0 puts ``per_file`` episodes in each data and video file."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    names = list(names) if names is not None else list(G1_INSPIRE.joint_names)
    order = list(column_order) if column_order is not None else list(range(len(names)))
    names = [names[i] for i in order]
    dim, fps = len(names), episodes[0].fps
    video_info = {"dtype": "video", "shape": [48, 64, 3], "names": ["height", "width",
                  "channel"], "info": {"video.fps": fps, "video.codec": "h264"}}
    features = {
        "observation.state": {"dtype": "float32", "shape": [dim],
                              "names": _shaped(names, names_shape)},
        "action": {"dtype": "float32", "shape": [dim], "names": _shaped(names, names_shape)},
        **({VIDEO_KEY: video_info} if video_episodes else {}),
        **{k: {"dtype": d, "shape": [1], "names": None} for k, d in (
            ("timestamp", "float32"), ("frame_index", "int64"), ("episode_index", "int64"),
            ("index", "int64"), ("task_index", "int64"))},
    }
    tasks = sorted({e.task for e in episodes})
    v3 = version == "v3.0"
    info = {"codebase_version": version, "robot_type": robot_type, "fps": fps,
            "total_episodes": len(episodes), "chunks_size": 1000, "features": features,
            "data_path": ("data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet" if v3
                          else "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}"
                          ".parquet"),
            "video_path": ("videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}"
                           ".mp4" if v3 else "videos/chunk-{episode_chunk:03d}/{video_key}/"
                           "episode_{episode_index:06d}.mp4")}
    (root / "meta").mkdir(parents=True, exist_ok=True)
    (root / "meta" / "info.json").write_text(json.dumps(info, indent=4))

    def table(i: int, ep: FixtureEpisode, first_index: int) -> pa.Table:
        n = ep.n
        return pa.table({
            "observation.state": _vector(ep.state[:, order], variable_lists),
            "action": _vector(ep.command[:, order], variable_lists),
            "timestamp": pa.array((np.arange(n) / fps).astype(np.float32)),
            "frame_index": pa.array(np.arange(n, dtype=np.int64)),
            "episode_index": pa.array(np.full(n, i, dtype=np.int64)),
            "index": pa.array(np.arange(first_index, first_index + n, dtype=np.int64)),
            "task_index": pa.array(np.full(n, tasks.index(ep.task), dtype=np.int64))})

    def numbers(i: int, ep: FixtureEpisode) -> list[int]:
        return [frame_number(i, f) for f in range(ep.n)]

    if not v3:
        start = 0
        for i, ep in enumerate(episodes):
            (root / "data" / "chunk-000").mkdir(parents=True, exist_ok=True)
            pq.write_table(table(i, ep, start), root / f"data/chunk-000/episode_{i:06d}.parquet")
            start += ep.n
            if i in video_episodes:
                write_video(root / f"videos/chunk-000/{VIDEO_KEY}/episode_{i:06d}.mp4",
                            numbers(i, ep), fps)
        with open(root / "meta" / "episodes.jsonl", "w") as f:
            for i, ep in enumerate(episodes):
                f.write(json.dumps({"episode_index": i, "tasks": [ep.task], "length": ep.n})
                        + "\n")
        with open(root / "meta" / "tasks.jsonl", "w") as f:
            for k, task in enumerate(tasks):
                f.write(json.dumps({"task_index": k, "task": task}) + "\n")
        return root

    rows: list[dict[str, object]] = []
    start = 0
    for file_index, first in enumerate(range(0, len(episodes), per_file)):
        group = list(range(first, min(first + per_file, len(episodes))))
        parts, video_numbers, t_from = [], [], 0.0
        for i in group:
            ep = episodes[i]
            parts.append(table(i, ep, start))
            row: dict[str, object] = {
                "episode_index": i, "length": ep.n, "data/chunk_index": 0,
                "data/file_index": file_index, "dataset_from_index": start,
                "dataset_to_index": start + ep.n, "meta/episodes/chunk_index": 0,
                "meta/episodes/file_index": 0}
            if tasks_in_episodes:
                row["tasks"] = [ep.task]
            if video_episodes:
                row.update({f"videos/{VIDEO_KEY}/chunk_index": 0,
                            f"videos/{VIDEO_KEY}/file_index": file_index,
                            f"videos/{VIDEO_KEY}/from_timestamp": t_from,
                            f"videos/{VIDEO_KEY}/to_timestamp": t_from + ep.n / fps})
                video_numbers += numbers(i, ep)
                t_from += ep.n / fps
            rows.append(row)
            start += ep.n
        path = root / f"data/chunk-000/file-{file_index:03d}.parquet"
        path.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(pa.concat_tables(parts), path)
        if video_episodes:
            write_video(root / f"videos/{VIDEO_KEY}/chunk-000/file-{file_index:03d}.mp4",
                        video_numbers, fps)
    (root / "meta" / "episodes" / "chunk-000").mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows), root / "meta/episodes/chunk-000/file-000.parquet")
    pq.write_table(pa.table({"task_index": pa.array(range(len(tasks)), pa.int64()),
                             "__index_level_0__": pa.array(tasks)}),
                   root / "meta" / "tasks.parquet")
    return root


# --- MCAP ------------------------------------------------------------------------------

_HEADER_DEF = """================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
"""
JOINT_STATE_DEF = ("std_msgs/Header header\nstring[] name\nfloat64[] position\n"
                   "float64[] velocity\nfloat64[] effort\n" + _HEADER_DEF)
COMPRESSED_IMAGE_DEF = "std_msgs/Header header\nstring format\nuint8[] data\n" + _HEADER_DEF
JOINT_STATE_JSONSCHEMA = {"type": "object", "properties": {
    "name": {"type": "array"}, "position": {"type": "array"}}}


def jpeg(number: int, size: tuple[int, int] = (64, 48)) -> bytes:
    """``code_image(number)`` as JPEG bytes."""
    import cv2

    ok, buf = cv2.imencode(".jpg", code_image(number, size))
    assert ok
    return buf.tobytes()


def _joint_msg(names: list[str], pos: np.ndarray, ns: int) -> dict[str, object]:
    return {"header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9}, "frame_id": ""},
            "name": names, "position": [float(x) for x in pos], "velocity": [], "effort": []}


def write_mcap(path: Path, ep: FixtureEpisode, names: Sequence[str], *,
               encoding: Literal["cdr", "json"] = "cdr",
               state_topic: str = "/robot/joint_states",
               command_topic: str | None = "/robot/joint_command",
               command_times: np.ndarray | None = None,
               extra_joint_topics: Sequence[str] = (), image_topic: str | None = None,
               finish: bool = True, chunk_size: int = 1024 * 1024,
               use_chunking: bool = True) -> Path:
    """An MCAP file of ``ep``: JointState state and command (``command_times``, seconds,
    default the state's), optionally a CompressedImage topic (CDR ``sensor_msgs`` or
    JSON ``foxglove.CompressedImage``) whose frame ``i`` is ``jpeg(i)``."""
    names = list(names)
    cmd_t = ep.t if command_times is None else np.asarray(command_times)
    events: list[tuple[int, str, object]] = []  # image events carry their frame number
    for i in range(ep.n):
        ns = T0_NS + round(float(ep.t[i]) * 1e9)
        events.append((ns, state_topic, _joint_msg(names, ep.state[i], ns)))
        for extra in extra_joint_topics:
            events.append((ns, extra, _joint_msg(names, ep.state[i], ns)))
        if image_topic is not None:
            events.append((ns + 1, image_topic, i))
    if command_topic is not None:
        for i, tc in enumerate(cmd_t):
            ns = T0_NS + round(float(tc) * 1e9)
            events.append((ns, command_topic, _joint_msg(names, ep.command[i], ns)))
    events.sort(key=lambda e: e[0])
    path.parent.mkdir(parents=True, exist_ok=True)
    f = open(path, "wb")  # noqa: SIM115  (closed below, also when finish=False)
    if encoding == "cdr":
        from mcap_ros2.writer import Writer as Ros2Writer

        w = Ros2Writer(f, chunk_size=chunk_size)
        js = w.register_msgdef("sensor_msgs/msg/JointState", JOINT_STATE_DEF)
        im = w.register_msgdef("sensor_msgs/msg/CompressedImage", COMPRESSED_IMAGE_DEF)
        for ns, topic, msg in events:
            if isinstance(msg, int):
                msg = {"header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                                  "frame_id": "head"}, "format": "jpeg", "data": jpeg(msg)}
            w.write_message(topic, im if topic == image_topic else js, msg, log_time=ns,
                            publish_time=ns)
        if finish:
            w.finish()
    else:
        from mcap.writer import Writer

        w2 = Writer(f, chunk_size=chunk_size, use_chunking=use_chunking)
        w2.start(profile="", library="fixtures")
        js_id = w2.register_schema("sensor_msgs/msg/JointState", "jsonschema",
                                   json.dumps(JOINT_STATE_JSONSCHEMA).encode())
        im_id = w2.register_schema("foxglove.CompressedImage", "jsonschema", b"{}")
        channels: dict[str, int] = {}
        for ns, topic, msg in events:
            if topic not in channels:
                channels[topic] = w2.register_channel(
                    topic, "json", im_id if topic == image_topic else js_id)
            if isinstance(msg, int):
                msg = {"timestamp": {"sec": ns // 10**9, "nsec": ns % 10**9},
                       "frame_id": "head", "format": "jpeg",
                       "data": base64.b64encode(jpeg(msg)).decode()}
            w2.add_message(channels[topic], log_time=ns, data=json.dumps(msg).encode(),
                           publish_time=ns)
        if finish:
            w2.finish()
    f.close()
    return path
