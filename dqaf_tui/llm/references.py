"""Captioned reference frames of the task's expert demonstration, ready for the VLM.

Each ``[reference] frames`` entry of the task file (``t``, ``subtask``, ``caption``)
becomes a :class:`ReferenceImage`: the reference episode's head-camera frame nearest
to ``t``, downscaled and base64 JPEG. The VLM backend takes them from a mapping (task
name -> images), a loader callable, or, by default, :func:`load_reference_images`,
which reads the reference episode folder named in the task file.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError
from dqaf_tui.llm.images import frame_b64, nearest_index, pick_camera
from dqaf_tui.task import ReferenceFrame, Task


@dataclass(frozen=True)
class ReferenceImage:
    """One captioned reference frame: time in the expert demo, 1-based subtask, caption,
    and the image as base64 JPEG."""

    t: float
    subtask: int
    caption: str
    image_b64: str


ReferenceLoader = Callable[[Task], Sequence[ReferenceImage]]
ReferenceSource = Mapping[str, Sequence[ReferenceImage]] | ReferenceLoader | None


def references_from_episode(episode: Episode, frames: Sequence[ReferenceFrame],
                            max_side: int = 448, quality: int = 85,
                            camera: str | None = None) -> list[ReferenceImage]:
    """The captioned frames of an already-read reference episode (frames that cannot
    be decoded are left out)."""
    cam = pick_camera(episode.frames, camera)
    if cam is None:
        return []
    src = episode.frames[cam]
    times = src.times()
    out = []
    for f in frames:
        i = nearest_index(times, f.t)
        b64 = frame_b64(src, i, max_side, quality) if i >= 0 else None
        if b64 is not None:
            out.append(ReferenceImage(t=f.t, subtask=f.subtask, caption=f.caption,
                                      image_b64=b64))
    return out


def read_reference_episode(task: Task) -> Episode | None:
    """The task's first reference episode, read from disk (None when the task names
    none). Raises :class:`DqafError` when it cannot be read."""
    if task.reference is None or not task.reference.all_episodes:
        return None
    path = task.reference.all_episodes[0]
    try:
        from dqaf_tui.sources.detect import discover
    except ImportError:  # format detection not available: xr_teleoperate folders only
        from dqaf_tui.sources.unitree_json import read_unitree_episode

        return read_unitree_episode(path, robot=task.robot)
    handles = discover(path, robot_hint=task.robot)
    if not handles:
        raise DqafError(f"{path}: no reference episode found")
    return handles[0].load()


def load_reference_images(task: Task, max_side: int = 448, quality: int = 85
                          ) -> list[ReferenceImage]:
    """The default loader: captioned frames from the reference episode on disk.

    Raises :class:`DqafError` when the reference episode cannot be read; returns an
    empty list when the task has no captioned frames."""
    if task.reference is None or not task.reference.frames:
        return []
    ep = read_reference_episode(task)
    if ep is None:
        return []
    return references_from_episode(ep, task.reference.frames, max_side, quality)
