"""Incremental reader of a growing xr_teleoperate ``data.json``.

The v1.3+ recorder writes ``{"info": ..., "text": ..., "data": [`` at the start, then
appends each frame as ``json.dumps(item, indent=4)`` separated by ``",\\n"``, and at
the end closes the array and the object (``"\\n]\\n}"``, or ``"\\n],\\n\\"rewards\\": {...}\\n}"``
in later versions). At any instant the file is a valid prefix of the final document.

:class:`DataJsonTail` keeps a byte offset and a small text buffer: each :meth:`poll`
reads only the bytes appended since the last call and returns the frames completed
in them, so the cost of a poll is proportional to the new bytes, not to the file size.
The top-level object is scanned key by key with ``json.JSONDecoder.raw_decode``
(which also accepts the ``NaN``/``Infinity`` literals Python's ``json.dumps`` writes).

A frame that is malformed in the middle of the file (not merely incomplete at its end)
is skipped up to the next frame separator and reported in ``problems``.
"""

from __future__ import annotations

import codecs
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

_WS = " \t\r\n"
_DECODER = json.JSONDecoder()
_FRAME_SEP = ",\n{"


@dataclass
class TailState:
    """Where the scanner is in the document."""

    in_object: bool = False      # consumed the opening '{'
    in_data: bool = False        # inside the "data" array
    data_done: bool = False      # saw the array's closing ']'
    terminated: bool = False     # saw the object's closing '}'
    expect_value: str | None = None  # key read, value pending
    resync: bool = False         # skipping a malformed frame


@dataclass
class DataJsonTail:
    """Incrementally parse a ``data.json`` that may still be growing."""

    path: Path
    header: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    frames_read: int = 0
    bytes_read: int = 0
    _buf: str = ""
    _state: TailState = field(default_factory=TailState)

    def __post_init__(self) -> None:
        self._utf8 = codecs.getincrementaldecoder("utf-8")(errors="replace")

    @property
    def terminated(self) -> bool:
        """True once the closing ``}`` of the document has been read."""
        return self._state.terminated

    def poll(self) -> list[dict[str, Any]]:
        """Read what was appended since the last call; return the newly complete frames."""
        with open(self.path, "rb") as f:
            f.seek(self.bytes_read)
            chunk = f.read()
        if not chunk:
            return []
        self.bytes_read += len(chunk)
        self._buf += self._utf8.decode(chunk)
        return self.feed_buffer()

    def feed_buffer(self) -> list[dict[str, Any]]:
        """Consume as much of the buffer as forms complete values."""
        out: list[dict[str, Any]] = []
        buf, pos, st = self._buf, 0, self._state
        n = len(buf)
        while True:
            while pos < n and buf[pos] in _WS:
                pos += 1
            if pos >= n or st.terminated:
                break
            if not st.in_object:
                if buf[pos] != "{":
                    self.problems.append("data.json does not start with '{'")
                    st.terminated = True
                    break
                st.in_object, pos = True, pos + 1
                continue
            if st.resync:
                nxt = buf.find(_FRAME_SEP, pos)
                end = buf.find("\n]", pos)
                if nxt < 0 and end < 0:
                    pos = max(pos, n - len(_FRAME_SEP))  # keep a possible partial marker
                    break
                if nxt >= 0 and (end < 0 or nxt < end):
                    pos, st.resync = nxt + 2, False
                else:
                    pos, st.resync = end + 1, False
                continue
            if st.in_data:
                c = buf[pos]
                if c == ",":
                    pos += 1
                    continue
                if c == "]":
                    st.in_data, st.data_done, pos = False, True, pos + 1
                    continue
                try:
                    value, end = _DECODER.raw_decode(buf, pos)
                except json.JSONDecodeError as e:
                    if e.pos >= n - 1 or _incomplete(buf, pos):
                        break  # the frame is still being written
                    self.problems.append(f"malformed frame after frame {self.frames_read} "
                                         f"({e.msg}); skipped")
                    st.resync = True
                    pos += 1
                    continue
                if isinstance(value, dict):
                    out.append(value)
                    self.frames_read += 1
                else:
                    self.problems.append(f"a data entry is a {type(value).__name__}, "
                                         "not a frame object; skipped")
                pos = end
                continue
            # top level of the object: a key, a value, a comma or the closing brace
            c = buf[pos]
            if st.expect_value is not None:
                if st.expect_value == "data":
                    if c != "[":
                        self.problems.append("'data' is not an array")
                        st.terminated = True
                        break
                    st.in_data, st.expect_value, pos = True, None, pos + 1
                    continue
                try:
                    value, end = _DECODER.raw_decode(buf, pos)
                except json.JSONDecodeError:
                    break  # header value still incomplete
                self.header[st.expect_value] = value
                st.expect_value, pos = None, end
                continue
            if c == ",":
                pos += 1
                continue
            if c == "}":
                st.terminated, pos = True, pos + 1
                continue
            if c == '"':
                colon = _key_end(buf, pos)
                if colon < 0:
                    break
                try:
                    key, _ = _DECODER.raw_decode(buf, pos)
                except json.JSONDecodeError:
                    break
                st.expect_value, pos = str(key), colon + 1
                continue
            self.problems.append(f"unexpected character {c!r} at the top level of data.json")
            st.terminated = True
            break
        self._buf = buf[pos:]
        return out


def _key_end(buf: str, pos: int) -> int:
    """Index of the ':' after the key string starting at ``pos``, or -1 if not yet there."""
    i = buf.find('"', pos + 1)
    while i > 0 and buf[i - 1] == "\\":
        i = buf.find('"', i + 1)
    if i < 0:
        return -1
    j = i + 1
    while j < len(buf) and buf[j] in _WS:
        j += 1
    return j if j < len(buf) and buf[j] == ":" else -1


def _incomplete(buf: str, pos: int) -> bool:
    """True when the value starting at ``pos`` has no top-level closing brace yet.

    A frame written with ``indent=4`` at the top level of the array closes with a
    ``"\\n}"`` at column 0; if none follows ``pos`` the frame is still being appended.
    """
    return buf.find("\n}", pos) < 0
