"""Cheap content fingerprints of episodes: has this episode changed since it was assessed?

A fingerprint is a short string, equal for two calls exactly when the metadata (and for
single files, the edges) it covers are equal. Whole files are never read, and nothing
is ever written: recordings are read-only to this program.

- An episode folder (xr_teleoperate: ``data.json`` + ``colors/``): the relative path,
  size and ``mtime_ns`` of ``data.json``, and for ``colors/`` (one ``os.scandir``) the
  number of files, the sum of their sizes and their latest ``mtime_ns``. It changes
  when ``data.json`` grows or is rewritten, and when an image is added, removed or
  rewritten (its mtime moves). A folder holding neither falls back to its own visible
  entries (name, kind, size, ``mtime_ns``; names starting with ``.`` are skipped, so a
  state folder inside does not count).
- A single file (``.mcap``, a parquet episode): its size, ``mtime_ns`` and its first
  and last 64 KiB.

The absolute location is not part of it: a tree copied with its times kept (``cp -a``)
keeps its fingerprints. The ``fp1:`` prefix names this recipe; changing the recipe means
a new prefix, which makes every episode look changed once.
"""

from __future__ import annotations

import os
import stat
from hashlib import blake2b
from pathlib import Path

_RECIPE = "fp1"
_EDGE = 64 * 1024
_DATA = "data.json"
_COLORS = "colors"


def fingerprint(path: Path | str) -> str:
    """The content fingerprint of the episode at ``path`` (a folder or a file), as
    ``"fp1:<32 hex digits>"`` (blake2b, 128 bits). Raises FileNotFoundError if
    ``path`` does not exist (other OSErrors pass through)."""
    path = Path(path)
    digest = blake2b(digest_size=16)
    info = os.stat(path)
    parts = _folder_parts(path) if stat.S_ISDIR(info.st_mode) else _file_parts(path, info)
    for part in parts:
        # Length-prefixed, so that no two different part lists hash the same input.
        digest.update(len(part).to_bytes(8, "little"))
        digest.update(part)
    return f"{_RECIPE}:{digest.hexdigest()}"


def _folder_parts(folder: Path) -> list[bytes]:
    parts: list[bytes] = []
    try:
        data = os.stat(folder / _DATA)
        parts.append(f"{_DATA}|{data.st_size}|{data.st_mtime_ns}".encode())
    except FileNotFoundError:
        data = None
    colors = _scan_summary(folder / _COLORS)
    if colors is not None:
        count, total, latest = colors
        parts.append(f"{_COLORS}|{count}|{total}|{latest}".encode())
    if data is None and colors is None:
        parts.append(b"entries")
        parts.extend(_visible_entries(folder))
    return parts


def _scan_summary(folder: Path) -> tuple[int, int, int] | None:
    """(file count, size sum, latest mtime_ns) of the files in ``folder``, or None if
    it does not exist. Files that vanish during the scan are left out."""
    count = total = latest = 0
    try:
        with os.scandir(folder) as entries:
            for entry in entries:
                try:
                    if not entry.is_file():
                        continue
                    info = entry.stat()
                except FileNotFoundError:
                    continue
                count += 1
                total += info.st_size
                latest = max(latest, info.st_mtime_ns)
    except (FileNotFoundError, NotADirectoryError):
        return None
    return count, total, latest


def _visible_entries(folder: Path) -> list[bytes]:
    rows: list[bytes] = []
    with os.scandir(folder) as entries:
        for entry in entries:
            if entry.name.startswith("."):
                continue
            try:
                info = entry.stat()
                kind = "d" if entry.is_dir() else "f"
            except FileNotFoundError:
                continue
            rows.append(f"{entry.name}|{kind}|{info.st_size}|{info.st_mtime_ns}".encode())
    return sorted(rows)


def _file_parts(path: Path, info: os.stat_result) -> list[bytes]:
    parts = [f"file|{info.st_size}|{info.st_mtime_ns}".encode()]
    with open(path, "rb") as handle:
        parts.append(handle.read(_EDGE))
        if info.st_size > _EDGE:
            handle.seek(max(_EDGE, info.st_size - _EDGE))
            parts.append(handle.read(_EDGE))
    return parts
