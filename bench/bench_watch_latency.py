"""Watcher latency: from the last frame written to the assessment stored.

    python bench/bench_watch_latency.py [--scale 1.0] [--semantic-s 2.0] [--feedback-s 3.0]
                                        [--no-offline]

The simulator records a 50 s episode (``--scale 0.2``: 10 s) at the recording rate,
with head-camera images, into a folder watched by the engine (``watch.engine.Engine``),
the task being the one ``simulate()`` writes (its ``task.toml`` given as the task file,
its first expert demo with images as the reference). Measured: from the moment the
writer has appended the terminating bytes of ``data.json`` to the wall time of the
engine's ``Assessed`` event (the assessment is committed to the store just before).

- embedded backends (``--no-vlm``: kinematic progress, template feedback): target < 1 s;
- the loopback model server (``tests/ollama_server.py``) answering each semantic (VLM)
  call after ``--semantic-s`` and the feedback call after ``--feedback-s`` (the paper's
  setting, ``method.md``: 43 s after the episode, 20 s when started during recording):
  target < 6 s, since during recording only the final update and the feedback are left;
- for comparison, offline: the same episode assessed after it ended with the same
  server, semantic updates one at a time and two at a time.

The server's answers are scripted, valid for the schemas sent: this measures the
program's scheduling, not a model.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from ollama_server import FakeOllama, feedback_answer

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.events import Assessed, Event
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.selection import select_model_backends
from dqaf_tui.session import ModelOptions, Session
from dqaf_tui.simulate import EpisodeSpec, simulate, write_episode
from dqaf_tui.sources.unitree_json import read_unitree_episode
from dqaf_tui.watch.engine import Engine

TASK = "pick can"
NOW_T = re.compile(r"now \(t = ([0-9.]+) s\)")


def vlm_answer(req: dict[str, Any], duration: float) -> str:
    """Progress that follows the clip's time ``t`` through the plan."""
    n = len(req["format"]["properties"]["subtask"]["enum"])
    t = float(NOW_T.search(req["messages"][-1]["content"]).group(1))  # type: ignore[union-attr]
    pos = min(0.999, t / duration) * n
    return json.dumps({"subtask": 1 + int(pos), "completion": int(100 * (pos % 1)),
                       "rationale": f"step {1 + int(pos)} at t={t:.1f} s", "anomaly": False})


class Waiter:
    """Collects Assessed events from the engine's threads."""

    def __init__(self) -> None:
        self.assessed: dict[str, Assessed] = {}
        self.cond = threading.Condition()

    def __call__(self, e: Event) -> None:
        if isinstance(e, Assessed):
            with self.cond:
                self.assessed[e.episode or ""] = e
                self.cond.notify_all()

    def wait(self, key: str, timeout: float) -> Assessed:
        with self.cond:
            if not self.cond.wait_for(lambda: key in self.assessed, timeout):
                raise TimeoutError(f"{key} was not assessed within {timeout:g} s")
            return self.assessed[key]


def watched(session: Session, root: Path, state: Path, key: str,
            spec: EpisodeSpec) -> tuple[float, Assessed, dict[str, Any], float]:
    """Record ``spec`` into the watched ``root``; returns the seconds from the end bytes
    to Assessed, the event, the stored report and the end's ``time.monotonic()``."""
    waiter = Waiter()
    (root / key).parent.mkdir(parents=True)
    engine = Engine(root, session, state_dir=state, on_event=waiter)
    engine.start()
    try:
        write_episode(spec, root / key, realtime=True)
        t_last, t_mono = time.time(), time.monotonic()
        event = waiter.wait(key, timeout=120)
        report = engine.store.latest_assessment(key)
    finally:
        engine.stop()
    assert report is not None
    return event.time - t_last, event, report.report, t_mono


def offline(task_file: Path, episode: Path, models: ModelOptions, concurrency: int,
            ) -> tuple[float, dict[str, Any]]:
    """Seconds to assess the finished episode with the model stages, read included."""
    session = Session(task_file=task_file)
    task, source = session.task_for(episode)
    settings = OllamaSettings(concurrency=concurrency, max_in_flight=concurrency)
    backends = select_model_backends(session.backends_for(task), task, models, settings)
    t0 = time.monotonic()
    report = assess(read_unitree_episode(episode), task, backends, session.context(source))
    return time.monotonic() - t0, report.model_dump(mode="json")


def describe(report: dict[str, Any]) -> str:
    trace = report["semantic_trace"]
    vlm = sum(u["source"] == "vlm" for u in trace)
    fb = {f["source"] for f in report["feedback"]}
    return (f"{vlm}/{len(trace)} updates from the VLM, feedback {'+'.join(sorted(fb))}, "
            f"score {report['quality']['score']:.1f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scale", type=float, default=1.0,
                    help="episode length as a fraction of 50 s (delays unchanged)")
    ap.add_argument("--semantic-s", type=float, default=2.0)
    ap.add_argument("--feedback-s", type=float, default=3.0)
    ap.add_argument("--no-offline", action="store_true", help="skip the offline figures")
    a = ap.parse_args(argv)
    spec = EpisodeSpec(seed=7, duration=50.0 * a.scale, cameras=("color_0",))
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        src = simulate(tmp / "task" / TASK, n_good=0, n_bad=0, n_experts=1, seed=3,
                       images=True, cameras=("color_0",), expert_images="reference")
        assert src.task_file is not None
        key = f"{TASK}/episode_0001"
        print(f"episode: {spec.duration:g} s of motion at 30 fps, written at the recording "
              f"rate with color_0 images")

        sec, ev, rep, _ = watched(Session(task_file=src.task_file), tmp / "a", tmp / "sa",
                                  key, spec)
        duration = rep["episode"]["duration_s"]
        print(f"(a) embedded backends: {sec:6.2f} s from the last frame to the stored "
              f"assessment (target < 1 s; engine's own figure {ev.latency_s:.2f} s; "
              f"{rep['episode']['frames']} frames, {duration:.1f} s)")

        delays = {"vlm-test": a.semantic_s, "llm-test": a.feedback_s}

        def answer(req: dict[str, Any]) -> str:
            if req["model"].startswith("vlm-test"):
                return vlm_answer(req, duration)
            return feedback_answer(req)

        with FakeOllama(answer=answer,
                        delay=lambda req: delays[req["model"].split(":")[0]]) as server:
            models = ModelOptions(enabled=True, host=server.host, vlm_model="vlm-test",
                                  llm_model="llm-test")
            session = Session(task_file=src.task_file, models=models)
            sec, ev, rep, ended = watched(session, tmp / "b", tmp / "sb", key, spec)
            chats = server.chat_log()
            after = sum(r.started >= ended for r in chats)
            print(f"(b) model server, {a.semantic_s:g} s per semantic call, {a.feedback_s:g} s "
                  f"feedback: {sec:6.2f} s from the last frame to the stored assessment "
                  f"(target < 6 s; paper: 20 s live, 43 s after)")
            print(f"    {len(chats)} chat calls, {after} of them started after the last "
                  f"frame; {describe(rep)}")
            if not a.no_offline:
                ep = tmp / "b" / key
                for c in (1, 2):
                    secs, rep = offline(src.task_file, ep, models, c)
                    print(f"offline, after the episode, {c} semantic call(s) at a time: "
                          f"{secs:6.2f} s ({describe(rep)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
