"""The simulated task's files: ``task.toml`` and the ground-truth ``labels.csv``.

``task.toml`` follows ``interfaces.md``: name, description, robot, the 5-step plan,
coaching text and a ``[reference]`` with the expert demo (relative to the task file)
and captioned frames at that demo's phase boundaries (``t`` in seconds, 1-based
``subtask``). It is validated by loading it with :func:`dqaf_tui.task.load_task`.

``labels.csv``: ``episode,label,cause,t_start,t_end``; ``label`` is ``good`` or
``bad``; a good episode has one row with empty cause and times, a bad one a row per
cause (``jerk``, ``chatter``, ``stall``, ``saturation``, ``backtrack``, ``incomplete``)
with its window in seconds.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

from dqaf_tui.simulate.motion import PLAN
from dqaf_tui.simulate.scenario import SimulatedEpisode
from dqaf_tui.task import Task, load_task

LABEL_COLUMNS = ("episode", "label", "cause", "t_start", "t_end")

TASK_NAME = "pick_can"
DESCRIPTION = ("Pick up the red can on the table with the right hand, lift it, put it "
               "back down on its spot, then release it and bring the arm back to rest.")
COACHING = (
    "Move in one smooth motion per step and pause only where the plan does: at the can "
    "before closing the hand, and with the can lifted. Close the hand once and keep it "
    "closed until the can stands on the table again; do not pulse the grip. If the arm "
    "stops following you, a joint is at its limit: come back toward the middle of its "
    "range instead of pushing further. Do not stop halfway to think; if a step goes "
    "wrong, finish the episode and redo it. Open the hand and bring the arm back to rest "
    "before you stop the recording.")

#: Caption of the reference frame at the start of each plan step, and at the end.
CAPTIONS = {
    1: "Both arms at rest; the red can stands on its spot on the table",
    2: "The open right hand is at the can, ready to close around it",
    3: "The right hand is closed around the can, still on the table",
    4: "The can is held in the air above its spot",
    5: "The can stands back on its spot, the hand still around it",
}
END_CAPTION = "The hand is open and the right arm back at rest; the can on the table"


def _q(s: str) -> str:
    """A TOML basic string (JSON string escapes are valid TOML escapes)."""
    return json.dumps(s, ensure_ascii=False)


@dataclass(frozen=True)
class CaptionedFrame:
    t: float
    subtask: int
    caption: str


def reference_frames(sim: SimulatedEpisode) -> list[CaptionedFrame]:
    """Captioned frames at the phase boundaries of an expert demo, each moved to the
    nearest frame that has camera images (every ``image_every``-th frame)."""
    fps = sim.spec.fps
    k = sim.spec.image_every if sim.spec.images else 1
    last = (sim.n_frames - 1) // k * k
    out = []
    for step, t in sorted(sim.step_starts.items()):
        i = min(round(t * fps / k) * k, last)
        out.append(CaptionedFrame(round(i / fps, 3), step, CAPTIONS.get(step, PLAN[step - 1])))
    out.append(CaptionedFrame(round(last / fps, 3), int(sim.subtask[last]), END_CAPTION))
    return out


def task_toml(name: str, description: str, robot: str, plan: tuple[str, ...] | list[str],
              coaching: str, reference: str | None, frames: list[CaptionedFrame]) -> str:
    """The text of a task file (see the module docstring)."""
    lines = [f"name = {_q(name)}", f"description = {_q(description)}",
             f"robot = {_q(robot)}", "plan = ["]
    lines += [f"    {_q(step)}," for step in plan]
    lines += ["]", f"coaching = {_q(coaching)}"]
    if reference is not None:
        lines += ["", "[reference]", f"episode = {_q(reference)}", "frames = ["]
        lines += [f"    {{ t = {f.t:.3f}, subtask = {f.subtask}, caption = {_q(f.caption)} }},"
                  for f in frames]
        lines.append("]")
    return "\n".join(lines) + "\n"


def write_task_file(path: Path, robot: str, reference: str | None,
                    frames: list[CaptionedFrame], name: str = TASK_NAME,
                    description: str = DESCRIPTION, coaching: str = COACHING) -> Task:
    """Write the simulated task's ``task.toml`` and return it as loaded back."""
    path.write_text(task_toml(name, description, robot, PLAN, coaching, reference, frames),
                    encoding="utf-8")
    return load_task(path)


def label_rows(episode: str, sim: SimulatedEpisode) -> list[dict[str, str]]:
    """The ``labels.csv`` rows of one episode."""
    if not sim.causes:
        return [{"episode": episode, "label": "good", "cause": "", "t_start": "", "t_end": ""}]
    return [{"episode": episode, "label": "bad", "cause": c.kind.value,
             "t_start": f"{c.t_start:.2f}", "t_end": f"{c.t_end:.2f}"} for c in sim.causes]


def write_labels(path: Path, episodes: list[tuple[str, SimulatedEpisode]]) -> None:
    """Write ``labels.csv`` for ``(episode id, simulated episode)`` pairs."""
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.DictWriter(f, fieldnames=LABEL_COLUMNS, lineterminator="\n")
        w.writeheader()
        for name, sim in episodes:
            w.writerows(label_rows(name, sim))


def read_labels(path: Path) -> list[dict[str, str]]:
    """The rows of a ``labels.csv`` as dictionaries (strings, as written)."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))
