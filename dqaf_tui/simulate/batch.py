"""A whole simulated task folder: experts, operator episodes, task file and labels.

Layout written under ``out`` (the recorder's ``<task_dir>/<task_name>/``)::

    task.toml                     # unless a task is given
    experts/episode_0001 ...      # clean expert demos (the first is the reference)
    episode_0001 ...              # operator episodes, good and flawed, interleaved
    labels.csv                    # ground truth of the operator episodes

Every episode's seed derives from ``(seed, role, number)``, so one seed gives the same
bytes everywhere. Operator episode ``k`` of the flawed ones carries the defect kind
``DEFAULT_CYCLE[k % 6]`` at a typical window, unless ``defects`` are given (then every
flawed episode carries those).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from dqaf_tui.robots import PROFILES, HandType
from dqaf_tui.simulate.defects import Defect, DefectKind
from dqaf_tui.simulate.motion import PLAN
from dqaf_tui.simulate.scenario import (
    EpisodeSpec,
    SimulatedEpisode,
    default_text,
    simulate_episode,
)
from dqaf_tui.simulate.taskfile import reference_frames, write_labels, write_task_file
from dqaf_tui.simulate.write import write_episode
from dqaf_tui.task import TASK_FILE_NAME, Task

DEFAULT_CYCLE = (DefectKind.CHATTER, DefectKind.STALL, DefectKind.JERK,
                 DefectKind.SATURATION, DefectKind.BACKTRACK, DefectKind.INCOMPLETE)
LABELS_FILE = "labels.csv"
EXPERTS_DIR = "experts"
ExpertImages = Literal["all", "reference", "none"]
Log = Callable[[str], None]


@dataclass(frozen=True)
class PlannedEpisode:
    """One episode to write: its folder relative to the task folder and its spec."""

    folder: str
    spec: EpisodeSpec
    role: Literal["expert", "operator"]


@dataclass
class SimulationResult:
    """What :func:`write_task_folder` wrote."""

    out: Path
    task_file: Path | None
    labels_file: Path
    episodes: list[tuple[PlannedEpisode, SimulatedEpisode]] = field(default_factory=list)


def episode_seed(seed: int, role: str, number: int) -> int:
    """A 32-bit seed for episode ``number`` of ``role``, derived from ``seed``."""
    code = 1 if role == "expert" else 2
    return int(np.random.SeedSequence([seed, code, number]).generate_state(1)[0])


def task_text(task: Task | None) -> dict[str, str]:
    """The recorder's ``text`` block for ``task`` (the built-in pick task without one)."""
    if task is None:
        return default_text()
    plan = task.plan or list(PLAN)
    return {"goal": task.description or task.name, "desc": task.description or task.name,
            "steps": "; ".join(f"step{i}: {s}" for i, s in enumerate(plan, 1))}


def plan_episodes(n_good: int, n_bad: int, n_experts: int, seed: int, base: EpisodeSpec,
                  defects: tuple[Defect, ...] = (), expert_images: ExpertImages = "reference",
                  ) -> list[PlannedEpisode]:
    """The experts, then the operator episodes with good and bad ones interleaved."""
    if min(n_good, n_bad, n_experts) < 0:
        raise ValueError("episode counts must be >= 0")
    out = []
    for k in range(n_experts):
        images = base.images and (expert_images == "all" or
                                  (expert_images == "reference" and k == 0))
        spec = replace(base, seed=episode_seed(seed, "expert", k + 1), skill="expert",
                       defects=(), images=images)
        out.append(PlannedEpisode(f"{EXPERTS_DIR}/episode_{k + 1:04d}", spec, "expert"))
    order = np.random.default_rng(episode_seed(seed, "order", 0)).permutation(n_good + n_bad)
    for number, slot in enumerate(order, 1):
        bad = int(slot) >= n_good
        if not bad:
            ds: tuple[Defect, ...] = ()
        elif defects:
            ds = defects
        else:
            ds = (Defect(DEFAULT_CYCLE[(int(slot) - n_good) % len(DEFAULT_CYCLE)]),)
        spec = replace(base, seed=episode_seed(seed, "operator", number), skill="operator",
                       defects=ds)
        out.append(PlannedEpisode(f"episode_{number:04d}", spec, "operator"))
    return out


def check_free(out: Path, planned: list[PlannedEpisode], write_task: bool) -> None:
    """Raise FileExistsError if anything this run would write is already there."""
    targets = [out / p.folder for p in planned] + [out / LABELS_FILE]
    if write_task:
        targets.append(out / TASK_FILE_NAME)
    taken = [str(p) for p in targets if p.exists()]
    if taken:
        more = f" (and {len(taken) - 1} more)" if len(taken) > 1 else ""
        raise FileExistsError(f"{taken[0]} already exists{more}: choose an empty folder")


def write_task_folder(out: Path, planned: list[PlannedEpisode], task: Task | None = None,
                      realtime: bool = False, gap: float = 2.0, log: Log | None = None,
                      ) -> SimulationResult:
    """Write the planned episodes, ``task.toml`` (when ``task`` is None) and labels.

    In real-time mode the operator episodes are recorded at the recording rate, one
    after another with ``gap`` seconds between them; the experts are written at once.
    """
    out = Path(out)
    check_free(out, planned, task is None)
    sims = [simulate_episode(p.spec) for p in planned]  # every spec checked before writing
    out.mkdir(parents=True, exist_ok=True)
    result = SimulationResult(out, None, out / LABELS_FILE)
    n_live = 0
    for p, sim in zip(planned, sims, strict=True):
        live = realtime and p.role == "operator"
        if live and n_live and gap > 0:
            time.sleep(gap)
        n_live += live
        if live and log is not None:
            log(f"{p.folder}: recording {sim.n_frames / p.spec.fps:.1f} s ...")
        write_episode(p.spec, out / p.folder, realtime=live, sim=sim)
        result.episodes.append((p, sim))
        if log is not None:
            what = ", ".join(f"{c.kind.value} {c.t_start:.1f}-{c.t_end:.1f} s"
                             for c in sim.causes) or ("expert" if p.role == "expert" else "good")
            log(f"{p.folder}: {sim.n_frames} frames, {sim.n_frames / p.spec.fps:.1f} s, {what}")
    if task is None:
        hand = planned[0].spec.hand if planned else HandType.INSPIRE
        robot = next(n for n, prof in PROFILES.items() if prof.hand is hand)
        experts = [(p, s) for p, s in result.episodes if p.role == "expert"]
        ref = experts[0] if experts else None
        result.task_file = out / TASK_FILE_NAME
        write_task_file(result.task_file, robot, ref[0].folder if ref else None,
                        reference_frames(ref[1]) if ref else [])
    write_labels(result.labels_file, [(Path(p.folder).name, s) for p, s in result.episodes
                                      if p.role == "operator"])
    return result


def simulate(out: Path, n_good: int = 3, n_bad: int = 6, n_experts: int = 5, seed: int = 0,
             realtime: bool = False, *, fps: float = 30.0, duration: float | None = None,
             images: bool = True, defects: tuple[Defect, ...] = (), task: Task | None = None,
             hand: HandType | None = None, cameras: tuple[str, ...] = ("color_0",),
             jpeg_quality: int = 50, style: Literal["incremental", "at_once"] = "incremental",
             keys: Literal["ee", "avp"] = "ee", expert_images: ExpertImages = "reference",
             image_every: int = 1, gap: float = 2.0, log: Log | None = None,
             ) -> SimulationResult:
    """Simulate a task folder at ``out`` (see the module docstring).

    ``task``: use its text (and its robot's hand type) for the episodes and write no
    ``task.toml``; without it the simulated pick task's file is written, its reference
    being ``experts/episode_0001``. ``expert_images``: which experts get camera images
    (the reference only by default: the others serve calibration, which needs none);
    ``image_every``: images on every k-th frame only (see ``write.py``).
    """
    if hand is None:
        hand = PROFILES[task.robot].hand if task is not None and task.robot else \
            HandType.INSPIRE
    base = EpisodeSpec(fps=fps, duration=duration, hand=hand, cameras=cameras, images=images,
                       style=style, keys=keys, jpeg_quality=jpeg_quality,
                       image_every=image_every, text=task_text(task))
    planned = plan_episodes(n_good, n_bad, n_experts, seed, base, defects, expert_images)
    return write_task_folder(Path(out), planned, task, realtime, gap, log)
