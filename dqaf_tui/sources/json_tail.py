"""Incremental reader of a growing xr_teleoperate ``data.json``.

The v1.3+ recorder writes ``{"info": ..., "text": ..., "data": [`` at the start, then
appends each frame as ``json.dumps(item, indent=4)`` separated by ``",\\n"``, and at
the end closes the array and the object (``"\\n]\\n}"``, or ``"\\n],\\n\\"rewards\\": {...}\\n}"``
in later versions). At any instant the file is a valid prefix of the final document.

:class:`DataJsonTail` keeps a byte offset and a small text buffer: each :meth:`poll`
reads only the bytes appended since the last call and returns the frames completed
in them, so the cost of a poll is proportional to the new bytes, not to the file size.
The top-level object is scanned key by key. Each frame is parsed with ``orjson`` up to
its closing brace (found by its indentation) and, when that fails, with
``json.JSONDecoder.raw_decode``, which also accepts the ``NaN``/``Infinity`` literals
Python's ``json.dumps`` writes and tells an incomplete value from a malformed one.

A value that is merely cut short at the end of the buffer waits for more bytes. A
frame that is malformed in the middle of the file is skipped up to the next frame
separator and reported in ``problems``; a malformed document structure (not an
object, ``data`` not an array, a broken header value) stops the scan (``broken``).
Invalid UTF-8 is replaced by U+FFFD and reported.

Bounds: a poll reads at most ``chunk_bytes`` (``behind`` says whether more is there
already), so that a large file is parsed piece by piece instead of read whole; a file
larger than ``max_bytes`` raises :class:`TooBig` before anything is read; a value left
incomplete for more than :data:`MAX_PENDING_CHARS` (an unterminated string that keeps
growing) stops the scan, so the buffer never holds more than that. Problems describe
where and what is wrong, never quoting the file's text.
"""

from __future__ import annotations

import functools
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import orjson

_WS = " \t\r\n"
_DECODER = json.JSONDecoder()
#: What may follow the position of a decode error when the value is only cut short.
_LITERALS = ("NaN", "Infinity", "-Infinity", "true", "false", "null")
_NUMBER_TAIL = re.compile(r"[-+.eE0-9]*\Z")
#: Characters a value may run to before it is complete: a recorder frame is a few kB.
MAX_PENDING_CHARS = 16 * 1024 * 1024
#: Bytes read by one poll at most (:attr:`DataJsonTail.behind` tells of the rest).
CHUNK_BYTES = 16 * 1024 * 1024
_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_.-]{0,39}\Z")


class TooBig(ValueError):
    """The file is larger than the tail may read: ``size`` bytes, over ``limit``."""

    def __init__(self, size: int, limit: int) -> None:
        self.size, self.limit = size, limit
        super().__init__(f"data.json is {size} bytes, more than {limit}")


def _name(key: str) -> str:
    """A header key as it may be quoted in a message: a recorder-like name, else not."""
    return repr(key) if _KEY.match(key) else "(a key that is no recorder name)"


@dataclass
class TailState:
    """Where the scanner is in the document."""

    in_object: bool = False      # consumed the opening '{'
    in_data: bool = False        # inside the "data" array
    data_done: bool = False      # saw the array's closing ']'
    terminated: bool = False     # saw the object's closing '}'
    broken: bool = False         # the document structure is malformed: scanning stopped
    expect_value: str | None = None  # key read, value pending
    resync: bool = False         # skipping a malformed frame
    column: int | None = None    # column of the current character, when known
    frame_indent: int | None = None  # column of the frames' opening braces


@dataclass
class DataJsonTail:
    """Incrementally parse a ``data.json`` that may still be growing."""

    path: Path
    max_bytes: int | None = None
    """A file larger than this raises :class:`TooBig` (None: no limit)."""
    chunk_bytes: int = CHUNK_BYTES
    header: dict[str, Any] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    frames_read: int = 0
    bytes_read: int = 0
    _buf: str = ""
    _raw: bytes = b""            # trailing bytes of an incomplete UTF-8 character
    _state: TailState = field(default_factory=TailState)
    _last_idx: Any = None
    _size: int = 0

    @property
    def terminated(self) -> bool:
        """True once the closing ``}`` of the document has been read."""
        return self._state.terminated

    @property
    def broken(self) -> bool:
        """True when the document structure is malformed and scanning stopped."""
        return self._state.broken

    @property
    def pending_chars(self) -> int:
        """Characters read but not yet part of a complete value (a frame being written);
        0 while skipping a malformed frame (already in ``problems``)."""
        return 0 if self._state.resync else len(self._buf.strip())

    @property
    def behind(self) -> bool:
        """The last poll left bytes that were already in the file (poll again)."""
        return not (self._state.terminated or self._state.broken) \
            and self.bytes_read < self._size

    def poll(self) -> list[dict[str, Any]]:
        """Read what was appended since the last call, up to ``chunk_bytes``; return the
        newly complete frames.

        Raises ``OSError`` when the file cannot be read, :class:`TooBig` when it is
        larger than ``max_bytes``.
        """
        if self._state.terminated or self._state.broken:
            return []
        with open(self.path, "rb") as f:
            size = os.fstat(f.fileno()).st_size
            if self.max_bytes is not None and size > self.max_bytes:
                raise TooBig(size, self.max_bytes)
            if size < self.bytes_read:
                self._problem("data.json became shorter while being read (rewritten?); "
                              "reading stopped")
                self._state.broken = True
                return []
            f.seek(self.bytes_read)
            chunk = f.read(min(self.chunk_bytes, size - self.bytes_read))
            self._size = max(size, self.bytes_read + len(chunk))
        return self.feed(chunk)

    def feed(self, chunk: bytes) -> list[dict[str, Any]]:
        """Parse bytes that follow those already fed; return the newly complete frames."""
        if not chunk:
            return []
        self.bytes_read += len(chunk)
        data = self._raw + chunk
        cut = _complete_utf8(data)
        self._raw = data[cut:]
        try:
            text = data[:cut].decode("utf-8")
        except UnicodeDecodeError:
            text = data[:cut].decode("utf-8", errors="replace")
            self._problem("data.json holds invalid UTF-8 bytes (replaced by U+FFFD)")
        self._buf += text
        return self.feed_buffer()

    def _problem(self, message: str) -> None:
        if message not in self.problems:
            self.problems.append(message)

    def _stop(self, message: str) -> None:
        self._problem(message)
        self._state.broken = True

    def feed_buffer(self) -> list[dict[str, Any]]:
        """Consume as much of the buffer as forms complete values."""
        out: list[dict[str, Any]] = []
        buf, pos, st = self._buf, 0, self._state
        n = len(buf)
        while not (st.terminated or st.broken):
            start = pos
            while pos < n and buf[pos] in _WS:
                pos += 1
            if pos >= n:
                pos = start  # keep trailing whitespace: it tells the next line's indent
                break
            if pos > start:
                nl = buf.rfind("\n", start, pos)
                st.column = (pos - nl - 1) if nl >= 0 else (
                    None if st.column is None else st.column + pos - start)
            if not st.in_object:
                if buf[pos] != "{":
                    self._stop("data.json is not a JSON object (its first character "
                               "is not '{')")
                    break
                st.in_object, pos = True, pos + 1
            elif st.resync:
                found = self._resync(buf, pos)
                if found < 0:
                    pos = max(pos, n - 64)  # keep a possible partial separator
                    break
                st.resync, pos = False, found
            else:
                nxt = self._data_value(buf, pos, out) if st.in_data else self._top_level(buf, pos)
                if nxt is None:
                    break  # the value at pos is not complete yet
                pos = nxt
            st.column = None
        self._buf = buf[pos:]
        if len(self._buf) > MAX_PENDING_CHARS and not (st.resync or st.broken):
            self._stop(f"data.json holds a value of more than {MAX_PENDING_CHARS // 2**20} "
                       f"MiB {self._where()} that does not end (no recorder frame is that "
                       "long); reading stopped")
            self._buf = ""
        return out

    def _data_value(self, buf: str, pos: int, out: list[dict[str, Any]]) -> int | None:
        """Consume one item of the data array at ``pos``; None: wait for more bytes."""
        st = self._state
        c = buf[pos]
        if c == ",":
            return pos + 1
        if c == "]":
            st.in_data, st.data_done = False, True
            return pos + 1
        if st.frame_indent is None:
            st.frame_indent = st.column if st.column is not None else 0
        value, end = self._decode_frame(buf, pos)
        if end is None:
            return None
        if end < 0:
            self._problem(f"malformed frame {self._where()} ({value}); skipped")
            st.resync = True
            return pos + 1
        if isinstance(value, dict):
            out.append(value)
            self.frames_read += 1
            self._last_idx = value.get("idx")
        else:
            self._problem(f"data entry {self._where()} is a {type(value).__name__}, "
                          "not a frame object; skipped")
        return end

    def _where(self) -> str:
        if self.frames_read == 0:
            return "at the start of the data array"
        idx = self._last_idx
        if type(idx) is int:
            return f"after the frame with idx {idx}"
        return f"after frame {self.frames_read} of the data array"

    def _decode_frame(self, buf: str, pos: int) -> tuple[Any, int | None]:
        """(value, end); (None, None) when incomplete; (reason, -1) when malformed."""
        indent = " " * (self._state.frame_indent or 0)
        close = buf.find("\n" + indent + "}", pos)
        if close >= 0:
            end = close + len(indent) + 2
            try:
                return orjson.loads(buf[pos:end]), end
            except orjson.JSONDecodeError:
                pass  # NaN literals, a compact frame or a malformed one: decode exactly
        try:
            value, end = _DECODER.raw_decode(buf, pos)
        except json.JSONDecodeError as e:
            return (None, None) if _cut_short(buf, e) else (e.msg, -1)
        except RecursionError:
            return "nested too deeply", -1
        except ValueError as e:  # e.g. an integer literal with too many digits
            return str(e).split(":")[0], -1
        if end == len(buf) and isinstance(value, int | float):
            return None, None  # a number may still be growing
        return value, end

    def _resync(self, buf: str, pos: int) -> int:
        """Position of the next frame or of the array's end after ``pos``, -1 if none yet."""
        indent = self._state.frame_indent or 0
        m = _resync_pattern(indent).search(buf, pos)
        if m is None:
            return -1
        return m.end() - 1

    def _top_level(self, buf: str, pos: int) -> int | None:
        """Consume a key, a header value, a comma or the closing brace; None: wait."""
        st = self._state
        c = buf[pos]
        if st.expect_value is not None:
            key = st.expect_value
            if key == "data":
                if c != "[":
                    self._stop("'data' is not an array")
                    return pos
                st.in_data, st.expect_value = True, None
                return pos + 1
            try:
                value, end = _DECODER.raw_decode(buf, pos)
            except json.JSONDecodeError as e:
                if _cut_short(buf, e):
                    return None
                self._stop(f"the header value {_name(key)} is malformed ({e.msg})")
                return pos
            except (RecursionError, ValueError) as e:
                why = "nested too deeply" if isinstance(e, RecursionError) else str(e)
                self._stop(f"the header value {_name(key)} is malformed "
                           f"({why.split(':')[0]})")
                return pos
            if end == len(buf) and isinstance(value, int | float):
                return None
            self.header[key] = value
            st.expect_value = None
            return end
        if c == ",":
            return pos + 1
        if c == "}":
            st.terminated = True
            if not st.data_done:
                self._problem("data.json has no 'data' array")
            return pos + 1
        if c != '"':
            shown = f" {c!r}" if c.isascii() and c.isprintable() else ""  # one character
            self._stop(f"unexpected character{shown} at the top level of data.json")
            return pos
        try:
            key, end = _DECODER.raw_decode(buf, pos)
        except json.JSONDecodeError as e:
            if _cut_short(buf, e):
                return None
            self._stop(f"malformed key at the top level of data.json ({e.msg})")
            return pos
        j = end
        while j < len(buf) and buf[j] in _WS:
            j += 1
        if j >= len(buf):
            return None
        if buf[j] != ":":
            self._stop(f"the top-level key {_name(str(key))} is not followed by ':'")
            return pos
        st.expect_value = str(key)
        return j + 1


@functools.lru_cache(maxsize=8)
def _resync_pattern(indent: int) -> re.Pattern[str]:
    """The next frame separator (frames at column ``indent``) or the data array's end."""
    return re.compile(rf",\n {{{indent}}}\{{|\n {{0,{indent}}}\]")


def _cut_short(buf: str, err: json.JSONDecodeError) -> bool:
    """True when a decode error only means that the buffer ends inside the value.

    The decoder fails at the end of the buffer, at the start of an unterminated string
    (a JSON string cannot hold a raw newline, so it only runs off the end), or at the
    start of a literal or number that the end of the buffer cut short.
    """
    if err.msg.startswith("Unterminated string"):
        return True
    rest = buf[err.pos:]
    if len(rest) > 10:
        return False
    return (not rest or any(lit.startswith(rest) for lit in _LITERALS)
            or _NUMBER_TAIL.match(rest) is not None)


def _complete_utf8(data: bytes) -> int:
    """Length of the prefix of ``data`` that does not end inside a UTF-8 character."""
    n = len(data)
    for back in range(1, min(4, n) + 1):
        b = data[n - back]
        if b & 0xC0 == 0x80:
            continue  # a continuation byte: look further back for the lead byte
        need = 2 if b >> 5 == 0b110 else 3 if b >> 4 == 0b1110 else 4 if b >> 3 == 0b11110 else 1
        return n - back if need > back else n
    return n
