"""Writes episode folders in the exact byte layout of xr_teleoperate's recorder.

This is the station's recorder as seen from the file system (``recording-format.md``):

- ``style="incremental"`` (v1.3+): ``data.json`` starts as
  ``{\\n"info": <indent 4>,\\n"text": <indent 4>,\\n"data": [\\n``; for each frame the
  JPEGs are written first, then ``",\\n"`` (not before the first frame) and
  ``json.dumps(item, indent=4)`` are appended; the end appends ``"\\n]\\n}"``
  (``ending="plain"``) or ``"\\n],\\n\\"rewards\\": {...}\\n}"`` (``ending="rewards"``).
- ``style="at_once"`` (before v1.3): only JPEGs while recording, then the whole
  document in one ``json.dump(..., indent=4)`` at the end.
- ``keys="avp"``: avp_teleoperate-era ``left_hand``/``right_hand`` keys, ``"body": null``.

Nothing here fsyncs or renames, like the recorder.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

ARM_NAMES = {
    "left": ["kLeftShoulderPitch", "kLeftShoulderRoll", "kLeftShoulderYaw", "kLeftElbow",
             "kLeftWristRoll", "kLeftWristPitch", "kLeftWristyaw"],
    "right": ["kRightShoulderPitch", "kRightShoulderRoll", "kRightShoulderYaw", "kRightElbow",
              "kRightWristRoll", "kRightWristPitch", "kRightWristYaw"],
}


def info_block(fps: float, width: int = 640, height: int = 480) -> dict[str, Any]:
    """The ``info`` object the recorder writes (``joint_names`` mostly empty)."""
    return {
        "version": "1.0.0", "date": "2026-12-01", "author": "unitree",
        "image": {"width": width, "height": height, "fps": fps},
        "depth": {"width": width, "height": height, "fps": fps},
        "audio": {"sample_rate": 16000, "channels": 1, "format": "PCM", "bits": 16},
        "joint_names": {"left_arm": ARM_NAMES["left"], "left_ee": [], "right_arm":
                        ARM_NAMES["right"], "right_ee": [], "body": []},
        "tactile_names": {"left_ee": [], "right_ee": []},
        "sim_state": "",
    }


def frame_item(idx: int, colors: dict[str, str], state: dict[str, list[float]],
               action: dict[str, list[float]], keys: Literal["ee", "avp"] = "ee",
               ) -> dict[str, Any]:
    """One ``data`` entry; ``state``/``action`` map left_arm, right_arm, left_ee, right_ee."""

    def group(src: dict[str, list[float]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for k in ("left_arm", "right_arm", "left_ee", "right_ee"):
            name = k.replace("_ee", "_hand") if keys == "avp" else k
            out[name] = {"qpos": [float(x) for x in src.get(k, [])], "qvel": [], "torque": []}
        out["body"] = None if keys == "avp" else {"qpos": []}
        return out

    return {"idx": idx, "colors": colors, "depths": {}, "states": group(state),
            "actions": group(action), "tactiles": None, "audios": None, "sim_state": None}


@dataclass
class RecorderWriter:
    """Writes one episode folder the way the recorder does, frame by frame."""

    episode_dir: Path
    fps: float = 30.0
    text: dict[str, str] = field(default_factory=lambda: {
        "goal": "Pick up the can on the table.", "desc": "task description",
        "steps": "step1: do this; step2: do that; ..."})
    style: Literal["incremental", "at_once"] = "incremental"
    ending: Literal["plain", "rewards"] = "plain"
    keys: Literal["ee", "avp"] = "ee"
    jpeg_quality: int = 80
    jpeg_optimize: bool = False  # optimized Huffman tables: same pixels, smaller files
    _items: list[dict[str, Any]] = field(default_factory=list)
    _n: int = 0

    def create(self) -> None:
        for sub in ("colors", "depths", "audios"):
            (self.episode_dir / sub).mkdir(parents=True, exist_ok=True)
        if self.style == "incremental":
            with open(self.json_path, "w", encoding="utf-8") as f:
                f.write("{\n")
                f.write('"info": ' + json.dumps(info_block(self.fps), ensure_ascii=False,
                                                indent=4) + ",\n")
                f.write('"text": ' + json.dumps(self.text, ensure_ascii=False, indent=4) + ",\n")
                f.write('"data": [\n')

    @property
    def json_path(self) -> Path:
        return self.episode_dir / "data.json"

    def add(self, state: dict[str, list[float]], action: dict[str, list[float]],
            images: dict[str, np.ndarray] | None = None, idx: int | None = None,
            item_override: dict[str, Any] | None = None) -> None:
        """Append one frame: images first, then its JSON (``idx`` skips on drops)."""
        i = self._n if idx is None else idx
        self._n = i + 1
        colors: dict[str, str] = {}
        if images:
            import cv2

            params = [cv2.IMWRITE_JPEG_QUALITY, self.jpeg_quality]
            if self.jpeg_optimize:
                params += [cv2.IMWRITE_JPEG_OPTIMIZE, 1]
            for cam, img in images.items():
                name = f"{i:06d}_{cam}.jpg"
                cv2.imwrite(str(self.episode_dir / "colors" / name), img, params)
                colors[cam] = f"colors/{name}"
        item = item_override if item_override is not None else frame_item(
            i, colors, state, action, self.keys)
        if self.style == "incremental":
            with open(self.json_path, "a", encoding="utf-8") as f:
                if self._items:
                    f.write(",\n")
                f.write(json.dumps(item, ensure_ascii=False, indent=4))
        self._items.append(item if self.style == "at_once" else {"idx": i})

    def finish(self) -> None:
        """End the episode as the recorder's save does."""
        if self.style == "at_once":
            doc = {"info": info_block(self.fps), "text": self.text, "data": self._items}
            with open(self.json_path, "w", encoding="utf-8") as f:
                json.dump(doc, f, ensure_ascii=False, indent=4)
            return
        with open(self.json_path, "a", encoding="utf-8") as f:
            if self.ending == "rewards":
                f.write("\n],\n")
                f.write('"rewards": ' + json.dumps({"success": True}, indent=4) + "\n")
                f.write("}")
            else:
                f.write("\n]\n}")
