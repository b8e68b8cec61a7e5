"""The VLM semantic backend: progress from camera frames through a local Ollama model.

At each update time ``t`` the model gets the paper's structured context
(``method.md``): the task's captioned reference frames (each its own user message with
its caption as content), the anchor frame (the episode's first frame), a clip of
``clip_frames`` frames spread over ``[t - clip_seconds, t]`` and the plan; it answers
``(subtask, completion, rationale, anomaly)`` through the per-plan schema
(``schemas.semantic_answer_model``), validated and retried by the client. Only frames
up to ``t`` are used, so updates can run while the episode is still being recorded.

Updates are independent: :meth:`VlmProgress.update` takes one (thread-safe, usable
from a live watcher while recording), :meth:`VlmProgress.trace` runs many with
bounded concurrency. Failures raise :class:`~dqaf_tui.llm.client.LlmError`; the
fallback wrapper (``fallback.with_fallback``) turns them into kinematic updates.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping, Sequence
from typing import Any

from dqaf_tui.analysis.backends import progress_of
from dqaf_tui.episode import Episode
from dqaf_tui.errors import DqafError
from dqaf_tui.llm.client import LlmError, OllamaClient, dumps_compact
from dqaf_tui.llm.images import clip_indices, frame_b64, pick_camera
from dqaf_tui.llm.pool import run_bounded
from dqaf_tui.llm.references import ReferenceImage, ReferenceSource, load_reference_images
from dqaf_tui.llm.schemas import RATIONALE_MAX, schema_of, semantic_answer_model
from dqaf_tui.report import SemanticUpdate
from dqaf_tui.task import Task

SYSTEM = """You judge the progress of one teleoperation episode of a Unitree G1 humanoid \
robot from its head camera.
Task: {description}
Plan (ordered subtasks):
{plan}
You get, in this order: captioned reference frames from an expert demonstration of the \
same task; the anchor frame (the first frame of this episode); a clip of the latest \
frames up to the current time t.
Answer with one JSON object with exactly these fields:
- "subtask": integer 1..{n}, the plan step being worked on in the last clip frame;
- "completion": integer 0..100, how much of that step is done;
- "rationale": at most {rmax} characters, what the frames show;
- "anomaly": true if something is wrong (progress going backwards, repeated corrective \
motion, a dropped object, a scene unlike the expected state of the step), else false.
JSON schema of the answer: {schema}"""


def plan_of(task: Task) -> list[str]:
    """The plan to judge against; a task without one is judged as a single step."""
    return list(task.plan) or [task.description or task.name or "the task"]


class VlmProgress:
    """Semantic backend ``vlm:<model>`` (see the module docstring).

    ``references``: a mapping task name -> reference images, a callable
    ``(Task) -> images``, or None to read them from the task's reference episode
    (:func:`~dqaf_tui.llm.references.load_reference_images`), once per task.
    ``concurrency`` (default: the settings' ``concurrency``, 2) bounds ``trace()``.
    """

    def __init__(self, client: OllamaClient, model: str | None = None, *,
                 references: ReferenceSource = None, concurrency: int | None = None,
                 camera: str | None = None) -> None:
        self.client = client
        self.settings = client.settings
        self.model = model or self.settings.vlm_model
        self.name = f"vlm:{self.model}"
        self.concurrency = concurrency or self.settings.concurrency
        self.camera = camera
        self._references = references
        self._ref_cache: dict[str, list[ReferenceImage]] = {}
        self._ref_lock = threading.Lock()
        self.notes: list[str] = []

    # -- context -----------------------------------------------------------------------

    def references_for(self, task: Task) -> list[ReferenceImage]:
        """The task's reference images, loaded once per task (thread-safe). A reference
        episode that cannot be read gives none, and a note."""
        with self._ref_lock:
            if task.name in self._ref_cache:
                return self._ref_cache[task.name]
            src = self._references
            try:
                if isinstance(src, Mapping):
                    refs = list(src.get(task.name, ()))
                elif callable(src):
                    refs = list(src(task))
                else:
                    refs = load_reference_images(task, self.settings.max_side,
                                                 self.settings.jpeg_quality)
            except (DqafError, OSError) as e:
                refs = []
                self.notes.append(f"reference frames of task {task.name!r} cannot be "
                                  f"read ({e}): the VLM judges without them")
            self._ref_cache[task.name] = refs
            return refs

    def messages(self, episode: Episode, task: Task, t: float) -> list[dict[str, Any]]:
        """The chat messages of the update at ``t``; raises :class:`LlmError`
        (``no_frames``) when the episode has no decodable frame up to ``t``."""
        s = self.settings
        plan = plan_of(task)
        cam = pick_camera(episode.frames, self.camera)
        if cam is None:
            raise LlmError("no_frames", f"episode {episode.id} has no camera")
        src = episode.frames[cam]
        times = src.times()
        idx = clip_indices(times, t, s.clip_frames, s.clip_seconds)
        clip = [(float(times[i]), frame_b64(src, i, s.max_side, s.jpeg_quality)) for i in idx]
        clip = [(ti, b) for ti, b in clip if b is not None]
        if not clip:
            raise LlmError("no_frames", f"no decodable {cam} frame up to t={t:.2f} s")
        model = semantic_answer_model(len(plan))
        system = SYSTEM.format(
            description=task.description or task.name, n=len(plan),
            plan="\n".join(f"{k}. {step}" for k, step in enumerate(plan, 1)),
            rmax=RATIONALE_MAX,
            schema=dumps_compact(schema_of(model)))
        msgs: list[dict[str, Any]] = [{"role": "system", "content": system}]
        for ref in self.references_for(task):
            step = plan[ref.subtask - 1] if 0 < ref.subtask <= len(plan) else "?"
            msgs.append({"role": "user", "images": [ref.image_b64], "content": (
                f"Reference frame (expert demonstration, t={ref.t:.1f} s, subtask "
                f"{ref.subtask}: {step}): {ref.caption}")})
        anchor = frame_b64(src, 0, s.max_side, s.jpeg_quality) if len(times) else None
        if anchor is not None:
            msgs.append({"role": "user", "images": [anchor], "content": (
                f"Anchor frame: the first frame of this episode (t={float(times[0]):.1f} s).")})
        stamps = ", ".join(f"{ti:.1f}" for ti, _ in clip)
        msgs.append({"role": "user", "images": [b for _, b in clip], "content": (
            f"Clip: {len(clip)} frames of this episode at t = {stamps} s; the last one is "
            f"now (t = {t:.1f} s). Which plan step is active now and how complete is it? "
            "Answer with the JSON object only.")})
        return msgs

    # -- the backend -------------------------------------------------------------------

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        """The semantic update at ``t`` from frames up to ``t``; raises :class:`LlmError`."""
        plan = plan_of(task)
        msgs = self.messages(episode, task, t)
        answer, _ = self.client.chat_structured(
            self.model, msgs, semantic_answer_model(len(plan)),
            label=f"semantic t={t:.2f}", episode=episode.id)
        a: Any = answer
        return SemanticUpdate(
            t=round(float(t), 6), progress=round(progress_of(a.subtask, a.completion,
                                                              len(plan)), 3),
            subtask=a.subtask, completion=float(a.completion), rationale=a.rationale,
            anomaly=a.anomaly, source="vlm")

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        """Updates at ``times`` in order, ``concurrency`` at once; the first failure raises."""
        self.references_for(task)  # load once before the workers start
        return run_bounded(lambda t: self.update(episode, task, t), list(times),
                           self.concurrency)
