"""Reader of MCAP recordings (``mcap`` + ``mcap-ros2-support``).

Contract:

- One linear pass with ``mcap.stream_reader.StreamReader``: a file never finished
  (no footer) or cut short is read up to its last complete record (a record whose
  declared length runs past the end of the file is incomplete) and gets status
  ``aborted`` with the warning "truncated, N messages recovered".
- Decoding follows the channel's ``message_encoding`` (``cdr``: ``mcap_ros2``'s
  ``DecoderFactory``; ``json``: ``json.loads``), never the schema name. A channel that
  cannot be decoded is reported; it is fatal only for the state topic.
- Topics: ``McapTopics`` when given; otherwise the state is the ``JointState`` topic
  named "...state..." (or the only non-command one), the command the topic named
  "...command/action/cmd/target..."; ambiguity raises :class:`EpisodeReadError`
  listing the topics. Commands are ``name``/``position`` messages or a plain ``data``
  array in the state's order; without a command topic they are NaN (warned).
- Time base: log times; ``t`` = state log times minus the first. Commands are
  resampled onto it by zero-order hold: each state sample takes the latest command
  logged at or before it (NaN before the first command).
- Joint names map onto a G1 profile by name (``kLeftShoulderPitch``,
  ``left_shoulder_pitch_joint``), else onto a generic profile (``lerobot_meta``).
- Images (``sensor_msgs/msg/CompressedImage``, ``foxglove.CompressedImage``) are kept as
  record positions and log times; their bytes are read and decoded on ``read``.
"""

from __future__ import annotations

import base64
import json
import os
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.episode import Episode, EpisodeState, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.frames import downscale
from dqaf_tui.sources.lerobot_meta import JointMapping, columns_for, map_joints
from dqaf_tui.task import McapTopics

COMMAND_WORDS = ("command", "action", "cmd", "target")
_MAGIC_SIZE = 8


def _field(msg: Any, name: str) -> Any:
    return msg.get(name) if isinstance(msg, dict) else getattr(msg, name, None)


def _decoder(channel: Any, schema: Any) -> Callable[[bytes], Any]:
    """Decoder of one channel chosen by its message encoding; ValueError if none."""
    enc = str(channel.message_encoding).lower()
    if enc == "json":
        return json.loads
    if enc == "cdr":
        from mcap.exceptions import McapError
        from mcap_ros2.decoder import DecoderFactory

        try:
            dec = DecoderFactory().decoder_for("cdr", schema)
        except (McapError, ValueError, KeyError, TypeError, IndexError) as e:
            raise ValueError(f"its ros2msg schema cannot be parsed ({e})") from None
        if dec is None:
            raise ValueError("it is CDR without a ros2msg schema")
        return dec
    raise ValueError(f"message encoding {enc!r} is not supported")


@dataclass
class _Scan:
    """What a linear pass over the file found."""

    schemas: dict[int, Any] = field(default_factory=dict)
    channels: dict[int, Any] = field(default_factory=dict)
    kinds: dict[int, str] = field(default_factory=dict)
    joints: dict[int, list[tuple[int, bytes]]] = field(default_factory=dict)
    images: dict[int, list[tuple[int, int, int]]] = field(default_factory=dict)
    n_messages: int = 0
    complete: bool = False
    stop_reason: str = ""

    def schema_name(self, cid: int) -> str:
        sch = self.schemas.get(self.channels[cid].schema_id)
        return sch.name if sch is not None else "no schema"

    def topics(self) -> str:
        seen = {ch.topic: self.schema_name(cid) for cid, ch in sorted(self.channels.items())}
        return ", ".join(f"{t} ({s})" for t, s in sorted(seen.items())) or "none"


def _kind(topic: str, schema_name: str, topics: McapTopics | None) -> str:
    """'image', 'joint' (state/command candidate) or 'skip' for one channel."""
    if topics is not None and topic in (topics.state_topic, topics.command_topic):
        return "joint"
    images = topics.image_topics if topics is not None else []
    if (topic in images) if images else schema_name.endswith("CompressedImage"):
        return "image"
    if schema_name.endswith("JointState") or any(w in topic.lower() for w in COMMAND_WORDS):
        return "joint"
    return "skip"


def _scan(path: Path, topics: McapTopics | None) -> _Scan:
    from mcap.exceptions import EndOfFile, McapError
    from mcap.records import Channel, Chunk, Footer, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    scan = _Scan()

    def take(rec: Any, offset: int, slot: int) -> None:
        if isinstance(rec, Schema):
            scan.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            scan.channels[rec.id] = rec
            scan.kinds[rec.id] = _kind(rec.topic, scan.schema_name(rec.id), topics)
        elif isinstance(rec, Message):
            scan.n_messages += 1
            kind = scan.kinds.get(rec.channel_id)
            if kind == "joint":
                scan.joints.setdefault(rec.channel_id, []).append((rec.log_time, rec.data))
            elif kind == "image":
                scan.images.setdefault(rec.channel_id, []).append((rec.log_time, offset, slot))

    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        end = _MAGIC_SIZE
        first = os.pread(f.fileno(), 1, _MAGIC_SIZE)
        if first and first != b"\x01":  # an MCAP file begins with its Header record (0x01)
            raise EpisodeReadError(path, "is not MCAP (no header record after the magic "
                                         "bytes)")
        try:
            for rec in StreamReader(f, emit_chunks=True).records:
                start, end = end, f.tell()
                head = os.pread(f.fileno(), 9, start)
                if len(head) < 9 or start + 9 + struct.unpack("<BQ", head)[1] > size:
                    scan.stop_reason = "last record incomplete"
                    break
                if isinstance(rec, Chunk):
                    try:
                        inner = breakup_chunk(rec)
                    except Exception as e:  # zstd/lz4 errors of a damaged chunk
                        scan.stop_reason = f"chunk at byte {start} unreadable ({e})"
                        break
                    for k, r in enumerate(inner):
                        take(r, start, k)
                else:
                    take(rec, start, -1)
                if isinstance(rec, Footer):
                    scan.complete = True
        except (McapError, struct.error, ValueError, EOFError) as e:
            scan.complete = False
            scan.stop_reason = "the file ends inside a record" if isinstance(
                e, EndOfFile | struct.error) else (str(e) or type(e).__name__)
            if scan.n_messages == 0 and not scan.channels and end <= _MAGIC_SIZE:
                raise EpisodeReadError(path, f"is not MCAP ({scan.stop_reason})") from None
    return scan


def _message_data(path: Path, offset: int, slot: int, cache: dict[int, list[Any]]) -> bytes:
    """Bytes of the message at ``offset`` (``slot`` -1) or record ``slot`` of the chunk
    at ``offset``; the last chunk read is cached in ``cache``."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    if slot >= 0 and offset in cache:
        return cache[offset][slot].data
    with open(path, "rb") as f:
        f.seek(offset)
        _, length = struct.unpack("<BQ", f.read(9))
        body = ReadDataStream(BytesIO(f.read(length)))
    if slot < 0:
        return Message.read(body, length).data
    cache.clear()
    cache[offset] = records = breakup_chunk(Chunk.read(body))
    message = records[slot]
    assert isinstance(message, Message)  # the scan keeps the slots of messages only
    return message.data


@dataclass
class McapImageFrames:
    """One image topic: frame ``i`` is the message at ``refs[i]``, decoded on ``read``."""

    camera: str
    path: Path
    _times: np.ndarray
    refs: list[tuple[int, int]]
    channel: Any
    schema: Any
    _decode: Callable[[bytes], Any] | None = field(default=None, repr=False)
    _cache: dict[int, list[Any]] = field(default_factory=dict, repr=False)

    def times(self) -> np.ndarray:
        return self._times

    def __len__(self) -> int:
        return len(self.refs)

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        """BGR image of frame ``index``, downscaled; None when it cannot be decoded."""
        if not 0 <= index < len(self.refs):
            return None
        try:
            if self._decode is None:
                self._decode = _decoder(self.channel, self.schema)
            msg = self._decode(_message_data(self.path, *self.refs[index], self._cache))
            raw = _field(msg, "data")  # bytes (CDR) or base64 text (JSON)
            raw = base64.b64decode(raw) if isinstance(raw, str) else bytes(raw)
            import cv2

            img = cv2.imdecode(np.frombuffer(raw, dtype=np.uint8), cv2.IMREAD_COLOR)
        except Exception:  # a damaged or unexpected message reads as "no frame"
            return None
        return None if img is None else downscale(img, max_side)


def _pick(path: Path, scan: _Scan, topics: McapTopics | None) -> tuple[int, int | None]:
    """Channel ids of the state and command topics (see the module docstring)."""
    by_topic = {ch.topic: cid for cid, ch in sorted(scan.channels.items())}

    def commandish(topic: str) -> bool:
        return any(w in topic.lower() for w in COMMAND_WORDS)

    def named(topic: str | None, what: str) -> int | None:
        if topic is not None and topic not in by_topic:
            raise EpisodeReadError(path, f"{what} topic {topic!r} not in the file (topics: "
                                         f"{scan.topics()})")
        return None if topic is None else by_topic[topic]

    state = named(topics.state_topic if topics else None, "state")
    if state is None:
        js = [t for t, c in by_topic.items() if scan.schema_name(c).endswith("JointState")
              and not commandish(t)]
        cands = [t for t in js if "state" in t.lower()] or js
        if len(cands) != 1:
            problem = f"ambiguous state topic ({', '.join(cands)})" if cands else \
                "no JointState state topic"
            raise EpisodeReadError(path, f"{problem}; topics found: {scan.topics()}; set "
                                         "[mcap] state_topic in the task file")
        state = by_topic[cands[0]]
    command = named(topics.command_topic if topics else None, "command")
    if command is None and not (topics and topics.command_topic):
        cands = [t for t, c in by_topic.items() if c != state and commandish(t)
                 and scan.kinds.get(c) == "joint"]
        if len(cands) > 1:
            js = [t for t in cands if scan.schema_name(by_topic[t]).endswith("JointState")]
            cands = js if len(js) == 1 else cands
        if len(cands) > 1:
            raise EpisodeReadError(path, f"ambiguous command topic ({', '.join(cands)}); "
                                         f"topics found: {scan.topics()}; set [mcap] "
                                         "command_topic in the task file")
        command = by_topic[cands[0]] if cands else None
    return state, command


def _decode_all(scan: _Scan, cid: int) -> tuple[np.ndarray, list[Any]]:
    """Log times (sorted, stable) and decoded messages of one channel."""
    ch = scan.channels[cid]
    dec = _decoder(ch, scan.schemas.get(ch.schema_id))
    msgs = scan.joints.get(cid, [])
    order = sorted(range(len(msgs)), key=lambda i: msgs[i][0])
    return (np.array([msgs[i][0] for i in order], dtype=np.int64),
            [dec(msgs[i][1]) for i in order])


def _rows(msgs: list[Any], profile_cols: Callable[[list[str]], np.ndarray],
          default: np.ndarray, dim: int) -> tuple[np.ndarray, int]:
    """(N, dim) rows in profile layout; messages without names use ``default`` columns.
    Returns the rows and the number of malformed messages (their rows are NaN)."""
    out = np.full((len(msgs), dim), np.nan)
    cache: dict[tuple[str, ...], np.ndarray] = {}
    names: list[str] = []
    bad = 0
    for i, m in enumerate(msgs):
        pos = _field(m, "position")
        if pos is None or len(pos) == 0:
            pos = _field(m, "data")
        given = _field(m, "name")
        if given:
            names = [str(n) for n in given]
        try:
            vals = np.asarray(pos, dtype=np.float64).ravel()
        except (TypeError, ValueError):
            bad += 1
            continue
        if names:
            key = tuple(names)
            if key not in cache:
                cache[key] = profile_cols(names)
            cols = cache[key]
            if len(vals) != len(names):
                bad += 1
                continue
        else:
            cols = default
        ok = (cols >= 0) & (cols < len(vals))
        out[i, ok] = vals[cols[ok]]
    return out, bad


def read_mcap_episode(path: Path | str, robot_hint: str | None = None,
                      topics: McapTopics | None = None) -> Episode:
    """Read one MCAP file as an Episode (see the module docstring).

    Raises :class:`EpisodeReadError` when the file is missing or not MCAP, holds no
    usable state topic, or the topics are ambiguous.
    """
    path = Path(path)
    if not path.is_file():
        raise EpisodeReadError(path, "no such MCAP file")
    try:
        scan = _scan(path, topics)
    except OSError as e:
        raise EpisodeReadError(path, f"cannot be read ({e.strerror or e})") from None
    warnings: list[str] = []
    if not scan.complete:
        warnings.append(f"truncated, {scan.n_messages} messages recovered "
                        f"({scan.stop_reason or 'the file ends without a footer'})")
    state_cid, cmd_cid = _pick(path, scan, topics)
    state_topic = scan.channels[state_cid].topic
    try:
        st_ns, st_msgs = _decode_all(scan, state_cid)
    except Exception as e:  # schema parse failures of mcap_ros2 raise many types
        raise EpisodeReadError(path, f"state topic {state_topic} cannot be decoded: {e}") \
            from None
    first = next((m for m in st_msgs if len(_field(m, "position") or ())), None)
    if first is None:
        raise EpisodeReadError(path, f"state topic {state_topic} holds no joint positions")
    names = [str(n) for n in _field(first, "name") or ()] or None
    try:
        mapping = map_joints(names, len(_field(first, "position")), robot_hint, None,
                             state_topic)
    except (ValueError, KeyError) as e:
        raise EpisodeReadError(path, str(e).strip("\"'")) from None
    prof = mapping.profile
    warnings += mapping.warnings
    state, bad = _rows(st_msgs, lambda n: columns_for(prof, n), mapping.columns, prof.dim)
    if bad:
        warnings.append(f"{bad} {state_topic} messages malformed (values set to NaN)")
    keep = np.concatenate([[True], np.diff(st_ns) > 0])
    if not keep.all():
        warnings.append(f"{int((~keep).sum())} {state_topic} messages with a repeated log "
                        "time ignored")
        st_ns, state = st_ns[keep], state[keep]
    meta: dict[str, object] = {"state_topic": state_topic, "messages": scan.n_messages}
    command = _command(scan, cmd_cid, st_ns, names, mapping, meta, warnings)
    t = (st_ns - st_ns[0]).astype(np.float64) / 1e9
    fps = round(1.0 / float(np.median(np.diff(t))), 3) if len(t) > 1 else 30.0
    frames = {}
    for cid, refs in sorted(scan.images.items()):
        ch = scan.channels[cid]
        refs = sorted(refs)
        times = (np.array([r[0] for r in refs], dtype=np.int64) - st_ns[0]) / 1e9
        frames[ch.topic] = McapImageFrames(ch.topic, path, times.astype(np.float64),
                                           [(o, s) for _, o, s in refs], ch,
                                           scan.schemas.get(ch.schema_id))
    ep = Episode(id=path.stem, path=path, source_format=SourceFormat.MCAP, robot=prof,
                 fps=fps, t=t, state=state, command=command,
                 status=EpisodeState.COMPLETE if scan.complete else EpisodeState.ABORTED,
                 frames=dict(frames), meta=meta)
    for w in warnings:
        ep.warn(w)
    return ep


def _command(scan: _Scan, cid: int | None, st_ns: np.ndarray, state_names: list[str] | None,
             mapping: JointMapping, meta: dict[str, object], warnings: list[str],
             ) -> np.ndarray:
    """Commands on the state's time base by zero-order hold; NaN where none is known.
    Command names that match no profile joint fall back to the state's order."""
    prof = mapping.profile
    out = np.full((len(st_ns), prof.dim), np.nan)
    if cid is None:
        warnings.append(f"no command topic found (topics: {scan.topics()}): commands are NaN")
        return out
    topic = meta["command_topic"] = scan.channels[cid].topic

    def cols(names: list[str]) -> np.ndarray:
        c = columns_for(prof, names)
        same_len = state_names is not None and len(names) == len(state_names)
        return mapping.columns if (c < 0).all() and same_len else c

    try:
        cm_ns, cm_msgs = _decode_all(scan, cid)
        rows, bad = _rows(cm_msgs, cols, mapping.columns, prof.dim)
    except Exception as e:  # any decode failure leaves the command NaN, reported
        warnings.append(f"command topic {topic} cannot be decoded ({e}): commands are NaN")
        return out
    if bad:
        warnings.append(f"{bad} {topic} messages malformed (values set to NaN)")
    if len(cm_ns) == 0:
        warnings.append(f"command topic {topic} holds no message: commands are NaN")
        return out
    idx = np.searchsorted(cm_ns, st_ns, side="right") - 1
    have = idx >= 0
    out[have] = rows[idx[have]]
    if (~have).any():
        warnings.append(f"{int((~have).sum())} state samples before the first command: "
                        "command NaN there")
    return out
