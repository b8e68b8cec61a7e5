"""Episode folders written byte for byte the way the xr_teleoperate recorder writes them.

Values are chosen so that every column of every frame is distinct: a reader that mixed
up parts, sides, states and actions, or frames, would not reproduce them.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.simulate.recorder import RecorderWriter, frame_item

CAMS4 = ("color_0", "color_1", "color_2", "color_3")
_IMG = np.full((8, 8, 3), 128, dtype=np.uint8)


def part_values(i: int, hand_len: int, kind: str = "states") -> dict[str, list[float]]:
    """Distinct values for frame ``i`` (``kind`` is ``states`` or ``actions``)."""
    off = 0.0 if kind == "states" else 0.5
    b = 0.001 * i + off
    return {
        "left_arm": [b + 0.01 * j for j in range(7)],
        "right_arm": [b - 0.01 * j - 0.1 for j in range(7)],
        "left_ee": [0.2 + b / 10 + 0.01 * j for j in range(hand_len)],
        "right_ee": [0.3 + b / 10 + 0.01 * j for j in range(hand_len)],
    }


def expected_row(i: int, hand_len: int, kind: str = "states") -> list[float]:
    p = part_values(i, hand_len, kind)
    return p["left_arm"] + p["right_arm"] + p["left_ee"] + p["right_ee"]


def expected(idxs: list[int], hand_len: int) -> tuple[np.ndarray, np.ndarray]:
    """(state, command) arrays the reader must return for frames ``idxs``."""
    return (np.array([expected_row(i, hand_len, "states") for i in idxs]),
            np.array([expected_row(i, hand_len, "actions") for i in idxs]))


def item(i: int, hand_len: int = 6, cams: tuple[str, ...] = (), keys: str = "ee",
         ) -> dict[str, Any]:
    """The recorder's data entry for frame ``i`` (to be altered by a test)."""
    colors = {c: f"colors/{i:06d}_{c}.jpg" for c in cams}
    return frame_item(i, colors, part_values(i, hand_len, "states"),
                      part_values(i, hand_len, "actions"), keys)  # type: ignore[arg-type]


def add_frame(w: RecorderWriter, i: int, hand_len: int, cams: tuple[str, ...] = CAMS4,
              override: dict[str, Any] | None = None) -> None:
    """Append frame ``i`` with its images (only the cameras in ``cams``)."""
    w.add(part_values(i, hand_len, "states"), part_values(i, hand_len, "actions"),
          images={c: _IMG for c in cams}, idx=i, item_override=override)


def record(folder: Path, n: int = 5, hand_len: int = 6, cams: tuple[str, ...] = CAMS4,
           finish: bool = True, idxs: list[int] | None = None, **writer: Any,
           ) -> RecorderWriter:
    """Record a whole episode; extra keywords go to RecorderWriter (fps, style, ...)."""
    w = RecorderWriter(folder, **writer)
    w.create()
    for i in (range(n) if idxs is None else idxs):
        add_frame(w, i, hand_len, cams)
    if finish:
        w.finish()
    return w


def write_raw(w: RecorderWriter, text: str) -> None:
    """Append text to data.json as it stands (bytes the recorder would not write)."""
    with open(w.json_path, "a", encoding="utf-8") as f:
        f.write(text)


def raw_frame(obj: Any) -> str:
    """A data entry as the recorder serializes it (``json.dumps(..., indent=4)``)."""
    return json.dumps(obj, ensure_ascii=False, indent=4)


def checksums(folder: Path) -> dict[str, tuple[str, int, int]]:
    """Content hash, size and mtime of every file below ``folder``."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and not p.is_symlink():
            st = p.stat()
            out[str(p.relative_to(folder))] = (
                hashlib.sha256(p.read_bytes()).hexdigest(), st.st_size, st.st_mtime_ns)
    return out


def slow_reach(folder: Path, frames: int, *, finish: bool = False) -> Path:
    """``frames`` frames of a slow right-arm motion written as the recorder writes them
    (30 fps), the file closed only with ``finish``."""
    w = RecorderWriter(folder, fps=30.0)
    w.create()
    arm = [0.1, 0.2, 0.0, 0.5, 0.0, 0.0, 0.0]
    for i in range(frames):
        q = {"left_arm": arm, "right_arm": [a + 0.003 * i for a in arm],
             "left_ee": [1.0] * 6, "right_ee": [1.0] * 6}
        w.add(q, q)
    if finish:
        w.finish()
    return folder


def recorder_died_long_ago(folder: Path, seconds_ago: float = 3600.0) -> None:
    """An unterminated 1.5 s episode (45 frames of a slow right-arm motion) whose
    recorder stopped writing ``seconds_ago``: its files' times are set back so."""
    slow_reach(folder, 45)
    then = time.time() - seconds_ago
    for p in (folder / "data.json", folder / "colors"):
        os.utime(p, (then, then))
