"""The Episode: one teleoperation demonstration as arrays, whatever format it came from.

Contract:

- ``t`` (N,) seconds from the first frame, strictly increasing. Formats without
  timestamps (xr_teleoperate) use ``t = idx / fps``, so dropped frames leave gaps.
- ``state`` and ``command`` (N, D) float64, columns in the robot profile's layout
  (``left_arm, right_arm, left_hand, right_hand``); NaN marks a missing value.
- ``frames``: per camera, lazy references; nothing is decoded until asked.
- ``status``: ``complete`` (the recording ended properly), ``aborted`` (the recorder
  died: the frames up to the last complete one), or ``recording`` (still growing).
- ``warnings``: what was wrong or unusual while reading, in words.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Protocol, TypeGuard

import numpy as np

from dqaf_tui.robots import ARMS, HANDS, BodyPart, RobotProfile

#: Recording rates (Hz) a teleoperation episode can have: the G1 recorder writes 30 Hz,
#: cameras and joint streams run at most at a few hundred. Outside this range the value is
#: a corrupt header, not a rate, and sizing filters by it would exhaust memory (a
#: 1e5 Hz header asked the smoothing filter for a 400 000-sample window).
PLAUSIBLE_FPS = (1.0, 1000.0)


def plausible_fps(fps: object) -> TypeGuard[int | float]:
    """``fps`` is a finite number inside :data:`PLAUSIBLE_FPS` (a bool is no number)."""
    return (isinstance(fps, int | float) and not isinstance(fps, bool)
            and math.isfinite(fps) and PLAUSIBLE_FPS[0] <= fps <= PLAUSIBLE_FPS[1])


class EpisodeState(StrEnum):
    """Where an episode is, from its first file to its assessment: the one list of
    states the readers, the watcher, the store and the screens share.

    An :class:`Episode` read from disk is ``COMPLETE`` (its file ends as the format
    requires), ``ABORTED`` (it stops mid-file and nothing is writing it any more) or
    ``RECORDING`` (still being written); the watcher and the store also know the
    episode before it is read (``DISCOVERED``) and around its assessment
    (``ANALYZING``, ``ASSESSED``, ``FAILED``).
    """

    DISCOVERED = "discovered"
    RECORDING = "recording"
    COMPLETE = "complete"
    ABORTED = "aborted"
    ANALYZING = "analyzing"
    ASSESSED = "assessed"
    FAILED = "failed"


class SourceFormat(StrEnum):
    UNITREE_JSON = "unitree_json"
    LEROBOT = "lerobot"
    MCAP = "mcap"


class FrameSource(Protocol):
    """Lazy access to one camera's frames. Implementations decode on demand only."""

    camera: str

    def times(self) -> np.ndarray:
        """Time (s) of every available frame of this camera, increasing."""
        ...

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        """Frame ``index`` of ``times()`` as a BGR uint8 image downscaled so that its
        longer side is at most ``max_side``; None (never an exception) if it cannot be
        decoded."""
        ...


@dataclass
class Episode:
    """One episode as arrays. See the module docstring for the contract."""

    id: str
    path: Path
    source_format: SourceFormat
    robot: RobotProfile
    fps: float
    t: np.ndarray
    state: np.ndarray
    command: np.ndarray
    status: EpisodeState = EpisodeState.COMPLETE
    frames: dict[str, FrameSource] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    task_text: str | None = None
    meta: dict[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, d = len(self.t), self.robot.dim
        for name in ("state", "command"):
            arr = getattr(self, name)
            if arr.shape != (n, d):
                raise ValueError(f"{name} has shape {arr.shape}, expected ({n}, {d}) "
                                 f"for robot {self.robot.name}")

    @property
    def n_frames(self) -> int:
        return len(self.t)

    @property
    def duration(self) -> float:
        """Duration in seconds: ``t[-1] - t[0] + 1/fps`` (each sample covers one period)."""
        if self.n_frames == 0:
            return 0.0
        return float(self.t[-1] - self.t[0] + 1.0 / self.fps)

    def part(self, part: BodyPart, kind: str = "command") -> np.ndarray:
        """The (N, k) columns of one body part from ``command`` or ``state``."""
        arr = self.command if kind == "command" else self.state
        sl = self.robot.slices().get(part)
        return arr[:, sl] if sl is not None else np.zeros((self.n_frames, 0))

    def arms(self, kind: str = "command") -> np.ndarray:
        """(N, k) arm columns (left then right)."""
        arr = self.command if kind == "command" else self.state
        return arr[:, self.robot.columns(ARMS)]

    def hand_closure(self, part: BodyPart, kind: str = "command") -> np.ndarray | None:
        """Normalized closure (N,) 0 open .. 1 closed of one hand, or None if the robot
        has no such hand. A hand without a known model returns its mean raw position."""
        if part not in HANDS:
            raise ValueError(f"{part} is not a hand")
        q = self.part(part, kind)
        if q.shape[1] == 0:
            return None
        model = self.robot.hand_models.get(part)
        return model.closure(q) if model is not None else q.mean(axis=1)

    def hands(self) -> Sequence[BodyPart]:
        """The hands this robot has."""
        return [h for h in HANDS if h in self.robot.slices()]

    def warn(self, message: str) -> None:
        if message not in self.warnings:
            self.warnings.append(message)
