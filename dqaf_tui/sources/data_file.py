"""An xr_teleoperate episode's ``data.json`` as a file: is it there, is it a file, and
reading it within bounds.

A data.json larger than :data:`MAX_DATA_BYTES` is refused before anything is read, with
an error naming its size: a file read whole costs about twice its size in memory, and
no teleoperated take comes near the limit (the recorder writes about 5 kB per frame,
so 256 MiB is some 50 000 frames, half an hour at 30 Hz).
"""

from __future__ import annotations

import stat
from pathlib import Path

from dqaf_tui.errors import EpisodeReadError

DATA_FILE = "data.json"
#: The largest data.json read, in bytes (256 MiB; module docstring).
MAX_DATA_BYTES = 256 * 1024 * 1024


def too_big(size: int, limit: int) -> str:
    """The error for a data.json of ``size`` bytes over ``limit``."""
    return (f"is {_size(size)}, more than the {_size(limit)} a recording may hold: not read "
            "(not a teleoperation episode, or a damaged file)")


def _size(n: int) -> str:
    """``n`` bytes in binary units, as the limit is set: ``1.9 GiB``, ``256 MiB``."""
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= scale:
            return f"{n / scale:.1f}".removesuffix(".0") + f" {unit}"
    return f"{n} bytes"


def _mode(path: Path, missing: EpisodeReadError) -> int:
    try:
        return path.stat().st_mode
    except FileNotFoundError:
        raise missing from None
    except OSError as e:  # a symlink loop, a folder that cannot be searched
        raise EpisodeReadError(path, f"cannot be opened ({e.strerror or e})") from None


def check_folder(folder: Path) -> Path:
    """The folder's data.json, or an EpisodeReadError saying why there is none."""
    if not stat.S_ISDIR(_mode(folder, EpisodeReadError(folder, "no such episode folder"))):
        raise EpisodeReadError(folder, "is not a folder")
    data = folder / DATA_FILE
    mode = _mode(data, EpisodeReadError(folder, "holds no data.json (not an episode, or a "
                                                "pre-v1.3 recording still being recorded)"))
    if stat.S_ISDIR(mode):
        raise EpisodeReadError(data, "is a directory, not a file")
    if not stat.S_ISREG(mode):
        raise EpisodeReadError(data, "is not a regular file")
    return data


def read_capped(data: Path, max_bytes: int = MAX_DATA_BYTES) -> bytes:
    """The whole of ``data``, refused beyond ``max_bytes`` (checked before reading, and
    on the bytes read, should the file have grown meanwhile). Raises EpisodeReadError."""
    try:
        size = data.stat().st_size
        if size > max_bytes:
            raise EpisodeReadError(data, too_big(size, max_bytes))
        raw = data.read_bytes()
    except OSError as e:
        raise EpisodeReadError(data, f"cannot be read ({e.strerror or e})") from None
    if len(raw) > max_bytes:
        raise EpisodeReadError(data, too_big(len(raw), max_bytes))
    return raw
