"""Watcher latency: from the last frame written to the assessment stored.

    python bench/bench_watch_latency.py [--scale 1.0] [--semantic-s 2.0] [--feedback-s 3.0]
                                        [--backlog 6] [--no-offline]

The simulator records a 50 s episode (``--scale 0.2``: 10 s) at the recording rate,
with head-camera images, into a folder watched by the engine (``watch.engine.Engine``),
the task being the one ``simulate()`` writes (its ``task.toml`` given as the task file,
its first expert demo with images as the reference). Measured: from the moment the
writer has appended the terminating bytes of ``data.json`` to the wall time of the
engine's ``Assessed`` events (each assessment is committed to the store just before).

- embedded backends (``--no-vlm``: kinematic progress, template feedback): target < 1 s;
- the loopback model server (``tests/ollama_server.py``) answering each semantic (VLM)
  call after ``--semantic-s`` and the feedback call after ``--feedback-s`` (the paper's
  setting, ``method.md``: 43 s after the episode, 20 s when started during recording):
  two figures, the *provisional* assessment (complete: VLM updates so far, kinematic
  progress for the final one, template feedback; target < 0.5 s) and the *final* model
  assessment (target <= 3 s: the feedback call starts with the provisional assessment,
  beside the final VLM update, and is reused when that update leaves the evidence as
  it was; its floor is the feedback call itself, ``--feedback-s``);
- with a backlog (``--backlog N``, default 6: takes of 20 s the start-up scan finds,
  the take recorded 1 s after start, same server): seconds from start to the
  backlog's last first (provisional, embedded) assessment, and the take's provisional
  and final figures as above (it has a worker of its own; the backlog's model passes
  wait while it is recorded: at most the one under way competes with it);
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
from dataclasses import dataclass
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
        self.assessed: dict[str, list[Assessed]] = {}
        self.cond = threading.Condition()

    def __call__(self, e: Event) -> None:
        if isinstance(e, Assessed):
            with self.cond:
                self.assessed.setdefault(e.episode or "", []).append(e)
                self.cond.notify_all()

    def wait(self, key: str, timeout: float) -> list[Assessed]:
        """Every Assessed event of ``key`` up to its final (not provisional) one."""
        def final() -> bool:
            return any(not e.provisional for e in self.assessed.get(key, []))

        with self.cond:
            if not self.cond.wait_for(final, timeout):
                raise TimeoutError(f"{key} was not assessed within {timeout:g} s")
            return list(self.assessed[key])


@dataclass
class Watched:
    """One take recorded while watching: seconds from its end bytes to the provisional
    Assessed event (None without one) and to the final one, the final event, the
    stored final report and the end's ``time.monotonic()``."""

    provisional_s: float | None
    final_s: float
    final: Assessed
    report: dict[str, Any]
    ended: float
    stored: int
    backlog_s: float | None = None


def watched(session: Session, root: Path, state: Path, key: str,
            spec: EpisodeSpec, backlog: int = 0) -> Watched:
    """Record ``spec`` into the watched ``root`` and wait for its final assessment;
    with ``backlog``, that many finished takes are there before the engine starts and
    the take begins 1 s after it (``Watched.backlog_s``: from the start to the last
    of their first assessments)."""
    waiter = Waiter()
    (root / key).parent.mkdir(parents=True)
    old = [f"{TASK}/backlog_{i:04d}" for i in range(backlog)]
    for i, k in enumerate(old):
        write_episode(EpisodeSpec(seed=100 + i, duration=20.0, cameras=("color_0",)), root / k)
    engine = Engine(root, session, state_dir=state, on_event=waiter)
    started = time.time()
    engine.start()
    try:
        if old:
            time.sleep(1.0)
        write_episode(spec, root / key, realtime=True)
        t_last, t_mono = time.time(), time.monotonic()
        events = waiter.wait(key, timeout=120)
        report = engine.store.latest_assessment(key)
        stored = len(engine.store.assessment_history(key))
        with waiter.cond:
            firsts = [min(e.time for e in waiter.assessed[k]) for k in old
                      if waiter.assessed.get(k)]
    finally:
        engine.stop()
    assert report is not None
    prov = next((e for e in events if e.provisional), None)
    final = next(e for e in events if not e.provisional)
    return Watched(None if prov is None else prov.time - t_last, final.time - t_last, final,
                   report.report, t_mono, stored,
                   max(firsts) - started if len(firsts) == len(old) and old else None)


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
    ap.add_argument("--backlog", type=int, default=6,
                    help="finished takes found at start-up for figure (c) (0: skip it)")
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

        w = watched(Session(task_file=src.task_file), tmp / "a", tmp / "sa", key, spec)
        rep = w.report
        duration = rep["episode"]["duration_s"]
        print(f"(a) embedded backends: {w.final_s:6.2f} s from the last frame to the stored "
              f"assessment (target < 1 s; engine's own figure {w.final.latency_s:.2f} s; "
              f"{rep['episode']['frames']} frames, {duration:.1f} s; "
              f"{'no provisional' if w.provisional_s is None else 'a provisional too'})")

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
            w = watched(session, tmp / "b", tmp / "sb", key, spec)
            chats = server.chat_log()
            after = [r for r in chats if r.started >= w.ended]
            feedback = sum(r.body["model"].startswith("llm-test") for r in after)
            prov = "none" if w.provisional_s is None else f"{w.provisional_s:6.2f} s"
            print(f"(b) model server, {a.semantic_s:g} s per semantic call, {a.feedback_s:g} s "
                  f"feedback, from the last frame:")
            print(f"    first complete (provisional) assessment: {prov} (target < 0.5 s)")
            print(f"    final model assessment:                  {w.final_s:6.2f} s "
                  f"(target <= 3 s, floor {a.feedback_s:g} s; before: 5.2 s; paper: 20 s "
                  f"live, 43 s after)")
            print(f"    {len(chats)} chat calls, {len(after)} of them started after the last "
                  f"frame ({feedback} feedback: "
                  f"{'reused' if feedback == 1 else 'asked again'}); {w.stored} assessments "
                  f"stored; final: {describe(w.report)}")
            if a.backlog:
                w = watched(Session(task_file=src.task_file, models=models), tmp / "c",
                            tmp / "sc", key, spec, backlog=a.backlog)
                prov = "none" if w.provisional_s is None else f"{w.provisional_s:6.2f} s"
                took = "not all" if w.backlog_s is None else f"{w.backlog_s:.2f} s"
                print(f"(c) with a backlog of {a.backlog} takes of 20 s found at start-up, "
                      f"the same server: all had their first assessment {took} after the "
                      f"start;")
                print(f"    the take recorded meanwhile: provisional {prov}, final "
                      f"{w.final_s:6.2f} s after its last frame")
            if not a.no_offline:
                ep = tmp / "b" / key
                for c in (1, 2):
                    secs, rep = offline(src.task_file, ep, models, c)
                    print(f"offline, after the episode, {c} semantic call(s) at a time: "
                          f"{secs:6.2f} s ({describe(rep)})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
