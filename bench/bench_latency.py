"""Post-episode latency of the model stages, after the episode vs during recording.

    python bench/bench_latency.py [--semantic-s 2.0] [--feedback-s 3.0] [--scale 1.0]
                                  [--duration 50] [--concurrency 1 2 4] [--live 1 2]

The paper's setting (``method.md``, Latency): a 50 s episode, updates every 2.5 s
(20 semantic calls of ~2.0 s each) and one ~3.0 s feedback call. The model server is
the loopback test server (``tests/ollama_server.py``) answering after those delays, so
this measures the program's scheduling, not a model. It reports the post-episode
latency, from "episode finished" to "feedback ready":

- after: all updates start when the episode has finished, ``concurrency`` at a time
  (sequential: ~20 x 2.0 + 3.0 = 43 s; 2 at a time: ~23 s; 4: ~13 s);
- live: the episode is written in real time by the recorder writer and read back by
  the incremental reader; each update starts as soon as its frames exist (``update()``
  while recording), so after the last frame only the final update and the feedback
  remain (~2.0 + 3.0 s);
- live, overlapped: the same, with the feedback call started at the last frame beside
  the final update, as the watcher does (``watch.provisional``: the feedback is asked
  for on the provisional assessment and kept when the final update leaves the evidence
  as it was): ~max(2.0, 3.0) s.

``--scale 0.1`` runs everything ten times faster (delays and recording); figures are
printed rescaled to the real setting.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from ollama_server import FakeOllama

from dqaf_tui.analysis.backends import update_times
from dqaf_tui.llm.client import OllamaClient
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.feedback import LlmFeedback
from dqaf_tui.llm.semantic import VlmProgress
from dqaf_tui.report import (
    Assessment,
    EpisodeInfo,
    Evidence,
    Provenance,
    Quality,
    ThresholdInfo,
)
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.unitree_json import UnitreeLiveReader, read_unitree_episode
from dqaf_tui.task import Task

FPS = 10.0
TASK = Task(name="pick", description="Pick up the can.",
            plan=["Reach the can", "Grasp the can", "Lift the can", "Release it"])


def record(folder: Path, seconds: float, pace: float = 0.0) -> None:
    """Write a synthetic episode (small moving-square JPEGs, a sine on the arms);
    ``pace`` > 0 writes it in real time scaled by ``pace`` (s of wall per s of episode)."""
    w = RecorderWriter(folder, fps=FPS)
    w.create()
    t0 = time.monotonic()
    for i in range(int(seconds * FPS)):
        if pace > 0:
            time.sleep(max(0.0, t0 + i / FPS * pace - time.monotonic()))
        img = np.zeros((48, 64, 3), np.uint8)
        x = int(i * 44 / (seconds * FPS))
        img[16:32, x:x + 16] = (0, 200, 255)
        q = [0.3 * np.sin(i / FPS)] * 7
        parts = {"left_arm": q, "right_arm": q, "left_ee": [0.0] * 7, "right_ee": [0.0] * 7}
        w.add(parts, parts, images={"color_0": img})
    w.finish()


def assessment(duration: float) -> Assessment:
    ev = [Evidence(id=f"E{k}", kind="telemetry", metric="gripper_chatter", value=3.0,
                   threshold=1.2, status="exceed", severity="major", t_start=10.0 * k,
                   t_end=10.0 * k + 2.5, subtask=k) for k in (1, 2, 3)]
    return Assessment(
        episode=EpisodeInfo(id="bench", path="bench", format="unitree_json",
                            duration_s=duration, frames=int(duration * FPS), fps=FPS,
                            status="complete"),
        quality=Quality(score=6.0, telemetry_score=6.0), metrics={},
        thresholds=ThresholdInfo(source="uncalibrated"), evidence=ev, verdict="fail",
        plan=list(TASK.plan), provenance=Provenance(version="bench"))


def stages(server: FakeOllama, concurrency: int) -> tuple[VlmProgress, LlmFeedback]:
    s = OllamaSettings(host=server.host, vlm_model="vlm-test", llm_model="llm-test",
                       concurrency=concurrency, max_in_flight=concurrency, timeout_s=60.0)
    client = OllamaClient(s)
    return VlmProgress(client, references={}), LlmFeedback(client)


def after(server: FakeOllama, folder: Path, duration: float, concurrency: int) -> float:
    """Seconds from "episode finished" to feedback ready, all updates after the end."""
    sem, fb = stages(server, concurrency)
    t0 = time.monotonic()
    ep = read_unitree_episode(folder)
    sem.trace(ep, TASK, update_times(ep.duration, 2.5))
    fb.write(assessment(ep.duration), TASK)
    return time.monotonic() - t0


def live(server: FakeOllama, root: Path, duration: float, concurrency: int,
         scale: float, overlap: bool = False) -> tuple[float, int]:
    """Seconds from the last frame to feedback ready, updates started while recording;
    also how many updates were left for after the episode. ``overlap``: the feedback
    call starts at the last frame, beside the updates still to come."""
    sem, fb = stages(server, concurrency)
    folder = root / f"live_{concurrency}{'_overlap' if overlap else ''}"
    writer = threading.Thread(target=record, args=(folder, duration, scale))
    writer.start()
    while not (folder / "data.json").exists():
        time.sleep(0.01)
    reader = UnitreeLiveReader(folder)
    times = update_times(duration, 2.5)
    pending: list[Future] = []
    pool = ThreadPoolExecutor(max_workers=concurrency)
    nxt = 0
    while True:
        reader.poll()
        done = not writer.is_alive() and reader.terminated
        recorded = reader.n_frames / FPS if done else (reader.n_frames - 1) / FPS
        if reader.n_frames and nxt < len(times) and times[nxt] <= recorded + 1e-9:
            ep = reader.episode()  # a snapshot of the frames so far (status "recording")
            while nxt < len(times) and times[nxt] <= recorded + 1e-9:
                pending.append(pool.submit(sem.update, ep, TASK, times[nxt]))
                nxt += 1
        if done:
            break
        time.sleep(0.02 * scale)
    t_end = time.monotonic()
    left = sum(not f.done() for f in pending)
    feedback = threading.Thread(target=fb.write, args=(assessment(duration), TASK))
    if overlap:
        feedback.start()
    for f in pending:
        f.result()
    pool.shutdown()
    if overlap:
        feedback.join()
    else:
        fb.write(assessment(duration), TASK)
    return time.monotonic() - t_end, left


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--semantic-s", type=float, default=2.0)
    ap.add_argument("--feedback-s", type=float, default=3.0)
    ap.add_argument("--duration", type=float, default=50.0)
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--concurrency", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--live", type=int, nargs="*", default=[1, 2])
    a = ap.parse_args(argv)
    k = a.scale
    delays = {"vlm-test": a.semantic_s * k, "llm-test": a.feedback_s * k}
    n = len(update_times(a.duration, 2.5))
    print(f"{a.duration:g} s episode, {n} semantic calls x {a.semantic_s:g} s, feedback "
          f"{a.feedback_s:g} s (scale {k:g}; figures below at scale 1)")
    with tempfile.TemporaryDirectory() as tmp, FakeOllama(
            delay=lambda req: delays.get(req["model"], 0.0)) as server:
        root = Path(tmp)
        record(root / "after", a.duration)
        for c in a.concurrency:
            secs = after(server, root / "after", a.duration, c)
            print(f"after the episode, concurrency {c}: {secs / k:6.1f} s "
                  f"(max {server.max_in_flight} in flight)")
            server.max_in_flight = 0
        for c in a.live:
            for overlap in (False, True):
                secs, left = live(server, root, a.duration, c, k, overlap)
                how = "feedback beside the last update" if overlap else "feedback after it"
                print(f"during recording,  concurrency {c}, {how}: {secs / k:6.1f} s after "
                      f"the last frame ({left} update(s) still running at the end)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
