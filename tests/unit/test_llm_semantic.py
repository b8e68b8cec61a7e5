"""The VLM semantic backend, its fallback wrapper and the trace fusion.

Run against a loopback server that speaks the Ollama API with scripted answers. The
tests prove code paths: which frames are sent (each frame's gray level encodes its
index, so the server side can tell which frames arrived), the message layout, the
per-plan schema, progress, bounded concurrency, the per-update fallback, the deadline
and the low-confidence marking. They never show that a model understood an image.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import re
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from ollama_server import FakeOllama, Fault, always, closed_port, fail_after

from dqaf_tui.analysis.fusion import fuse
from dqaf_tui.episode import Episode, EpisodeState, SourceFormat
from dqaf_tui.llm.client import OllamaClient
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.fallback import FallbackLog, with_fallback
from dqaf_tui.llm.health import HealthReport, ModelHealth
from dqaf_tui.llm.references import ReferenceImage, load_reference_images
from dqaf_tui.llm.selection import select_model_backends
from dqaf_tui.llm.semantic import VlmProgress
from dqaf_tui.report import SemanticUpdate
from dqaf_tui.robots import PROFILES
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.frames import JpegFrames
from dqaf_tui.task import Reference, ReferenceFrame, Task

FPS = 10.0
PLAN = ["Reach the can", "Grasp the can", "Lift the can", "Release"]
TASK = Task(name="pick", description="Pick up the can.", plan=PLAN)


def gray(i: int) -> np.ndarray:
    return np.full((60, 80, 3), (2 * i) % 250, dtype=np.uint8)


def index_of(b64: str) -> int:
    img = cv2.imdecode(np.frombuffer(base64.b64decode(b64), np.uint8), cv2.IMREAD_COLOR)
    return round(float(img.mean()) / 2)


def make_episode(folder: Path, seconds: float = 10.0, cams: tuple[str, ...] = ("color_0",),
                 ) -> Episode:
    n = int(seconds * FPS)
    t = np.arange(n) / FPS
    (folder / "colors").mkdir(parents=True, exist_ok=True)
    frames = {}
    for cam in cams:
        paths = []
        for i in range(n):
            p = folder / "colors" / f"{i:06d}_{cam}.jpg"
            cv2.imwrite(str(p), gray(i) if cam == "color_0" else np.full((60, 80, 3), 255,
                                                                         np.uint8))
            paths.append(p)
        frames[cam] = JpegFrames(cam, t, paths)
    robot = PROFILES["g1_dex3"]
    return Episode(id=folder.name, path=folder, source_format=SourceFormat.UNITREE_JSON,
                   robot=robot, fps=FPS, t=t, state=np.zeros((n, robot.dim)),
                   command=np.zeros((n, robot.dim)), frames=frames)


def answer_by_time(req: dict[str, Any]) -> str:
    """Subtask 1 + floor(t / 2.5), completion 50: the answer follows the prompt's t."""
    t = float(re.search(r"now \(t = ([0-9.]+) s\)", req["messages"][-1]["content"]).group(1))
    return json.dumps({"subtask": min(4, 1 + int(t // 2.5)), "completion": 50,
                       "rationale": f"at {t}", "anomaly": False})


@dataclass
class StubKinematic:
    """A kinematic backend stand-in: progress = 10 t."""

    name: str = "kinematic"
    calls: list[float] = field(default_factory=list)

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        self.calls.append(t)
        return SemanticUpdate(t=t, progress=min(100.0, 10 * t), subtask=1,
                              completion=min(100.0, 10 * t), source="kinematic")

    def trace(self, episode: Episode, task: Task, times: list[float]) -> list[SemanticUpdate]:
        return [self.update(episode, task, t) for t in times]


@pytest.fixture
def server() -> Iterator[FakeOllama]:
    with FakeOllama() as s:
        yield s


@pytest.fixture
def episode(tmp_path: Path) -> Episode:
    return make_episode(tmp_path / "episode_0001")


def vlm(server: FakeOllama | str, refs: Any = None, **kw: Any) -> VlmProgress:
    host = server if isinstance(server, str) else server.host
    opts: dict[str, Any] = {"backoff_s": 0.01, "timeout_s": 5.0, **kw}
    s = OllamaSettings(host=host, vlm_model="vlm-test", **opts)
    return VlmProgress(OllamaClient(s), references=refs if refs is not None else {})


REFS = {"pick": [ReferenceImage(0.0, 1, "hand at rest", base64.b64encode(
    cv2.imencode(".jpg", gray(111))[1].tobytes()).decode()),
    ReferenceImage(4.0, 2, "fingers close on the can", base64.b64encode(
        cv2.imencode(".jpg", gray(112))[1].tobytes()).decode())]}


def test_update_sends_structured_context(server: FakeOllama, episode: Episode) -> None:
    server.answer = lambda req: ('{"subtask": 2, "completion": 50, "rationale": "closing", '
                                 '"anomaly": true}')
    u = vlm(server, REFS).update(episode, TASK, 6.0)
    assert (u.subtask, u.completion, u.anomaly, u.source) == (2, 50.0, True, "vlm")
    assert u.progress == pytest.approx(100 / 4 * (1 + 0.5))
    [req] = server.chat_requests()
    msgs = req["messages"]
    assert msgs[0]["role"] == "system"
    assert all(f"{k}. {step}" in msgs[0]["content"] for k, step in enumerate(PLAN, 1))
    assert '"enum":[1,2,3,4]' in msgs[0]["content"]  # the schema is described in the prompt
    assert req["format"]["properties"]["subtask"]["enum"] == [1, 2, 3, 4]
    assert req["format"]["properties"]["rationale"]["maxLength"] == 300
    ref1, ref2, anchor, clip = msgs[1:]
    assert "hand at rest" in ref1["content"] and "subtask 1: Reach the can" in ref1["content"]
    assert "fingers close" in ref2["content"] and len(ref2["images"]) == 1
    assert [index_of(ref1["images"][0]), index_of(ref2["images"][0])] == [111, 112]
    assert [index_of(b) for b in anchor["images"]] == [0]
    assert [index_of(b) for b in clip["images"]] == [35, 41, 47, 53, 60]  # none after t
    assert all(not b.startswith("data:") for b in clip["images"])
    assert req["options"]["temperature"] == 0 and req["options"]["seed"] == 42
    assert req["options"]["num_ctx"] == 16384 and req["think"] is False


def test_frames_are_downscaled(server: FakeOllama, tmp_path: Path) -> None:
    ep = make_episode(tmp_path / "big", seconds=1.0)
    for p in ep.frames["color_0"].paths:  # type: ignore[attr-defined]
        cv2.imwrite(str(p), np.zeros((720, 1280, 3), np.uint8))
    vlm(server).update(ep, TASK, 1.0)
    img = server.chat_requests()[0]["messages"][-1]["images"][0]
    dec = cv2.imdecode(np.frombuffer(base64.b64decode(img), np.uint8), cv2.IMREAD_COLOR)
    assert dec.shape[:2] == (252, 448)


def test_clip_never_uses_frames_after_t(server: FakeOllama, episode: Episode) -> None:
    vlm(server).update(episode, TASK, 1.0)
    vlm(server).update(episode, TASK, 0.0)
    first, second = server.chat_requests()
    assert [index_of(b) for b in first["messages"][-1]["images"]] == [0, 2, 5, 7, 10]
    assert [index_of(b) for b in second["messages"][-1]["images"]] == [0]


def test_head_camera_is_chosen(server: FakeOllama, tmp_path: Path) -> None:
    ep = make_episode(tmp_path / "two", seconds=2.0, cams=("color_1", "color_0"))
    vlm(server).update(ep, TASK, 2.0)
    imgs = server.chat_requests()[0]["messages"][-1]["images"]
    assert [index_of(b) for b in imgs] == [0, 5, 10, 15, 19]  # color_1 is all white


def test_invalid_answer_retried_then_valid(server: FakeOllama, episode: Episode) -> None:
    answers = iter(['{"subtask": 7, "completion": 20, "rationale": "", "anomaly": false}',
                    '{"subtask": 3, "completion": 20, "rationale": "", "anomaly": false}'])
    server.answer = lambda req: next(answers)
    assert vlm(server).update(episode, TASK, 5.0).subtask == 3
    assert len(server.chat_requests()) == 2


@pytest.mark.parametrize("concurrency", [1, 2])
def test_trace_bounded_concurrency(server: FakeOllama, episode: Episode,
                                   concurrency: int) -> None:
    server.delay, server.answer = 0.15, answer_by_time
    times = [1.0, 2.5, 3.0, 5.0, 6.0, 7.5, 8.0, 9.9]
    t0 = time.monotonic()
    trace = vlm(server, concurrency=concurrency).trace(episode, TASK, times)
    elapsed = time.monotonic() - t0
    assert [u.t for u in trace] == times
    assert [u.subtask for u in trace] == [1, 2, 2, 3, 3, 4, 4, 4]
    assert server.max_in_flight == concurrency
    assert (elapsed >= 8 * 0.15) if concurrency == 1 else (elapsed < 8 * 0.15)


def test_reference_frames_read_from_the_reference_episode(tmp_path: Path) -> None:
    w = RecorderWriter(tmp_path / "experts" / "episode_0001", fps=10.0)
    w.create()
    arm = {"left_arm": [0.0] * 7, "right_arm": [0.0] * 7, "left_ee": [0.0] * 7,
           "right_ee": [0.0] * 7}
    for i in range(30):
        w.add(arm, arm, images={"color_0": gray(i)})
    w.finish()
    task = TASK.model_copy(update={"reference": Reference(
        episode=tmp_path / "experts" / "episode_0001",
        frames=[ReferenceFrame(t=0.0, subtask=1, caption="rest"),
                ReferenceFrame(t=2.0, subtask=3, caption="lifted")])})
    refs = load_reference_images(task)
    assert [(r.subtask, r.caption) for r in refs] == [(1, "rest"), (3, "lifted")]
    assert [index_of(r.image_b64) for r in refs] == [0, 20]


def test_unreadable_reference_is_a_note(server: FakeOllama, episode: Episode,
                                        tmp_path: Path) -> None:
    task = TASK.model_copy(update={"reference": Reference(
        episode=tmp_path / "missing", frames=[ReferenceFrame(t=0.0, subtask=1, caption="x")])})
    backend = VlmProgress(OllamaClient(OllamaSettings(host=server.host)), "vlm-test")
    backend.update(episode, task, 2.0)
    assert len(server.chat_requests()[0]["messages"]) == 3  # system, anchor, clip
    assert "cannot be read" in backend.notes[0]


def fallback_for(backend: VlmProgress, **kw: Any) -> Any:
    return with_fallback(backend, StubKinematic(), **kw)


def test_server_down_every_update_falls_back(episode: Episode) -> None:
    sem = fallback_for(vlm(f"127.0.0.1:{closed_port()}", concurrency=1), max_failures=2)
    times = [2.5, 5.0, 7.5, 9.9]
    trace = sem.trace(episode, TASK, times)
    assert [u.source for u in trace] == ["kinematic"] * 4
    assert [u.progress for u in trace] == [25.0, 50.0, 75.0, 99.0]
    kinds = [e.kind for e in sem.log.events(episode.id)]
    assert kinds.count("unreachable") == 2 and kinds.count("disabled") == 2
    assert sem.name_for(episode) == "kinematic"
    assert any("unreachable" in n for n in sem.log.notes(episode.id))


def test_crash_mid_episode_keeps_earlier_vlm_updates(server: FakeOllama,
                                                     episode: Episode) -> None:
    server.answer, server.fault = answer_by_time, fail_after(3)
    sem = fallback_for(vlm(server, retries=1, concurrency=1), max_failures=2)
    trace = sem.trace(episode, TASK, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    assert [u.source for u in trace] == ["vlm"] * 3 + ["kinematic"] * 4
    assert len(server.chat_requests()) == 3 + 2 * 2  # 2 failed updates x 2 tries, then skip
    assert sem.name_for(episode) == "vlm:vlm-test+kinematic"
    assert "server_error" in " ".join(sem.log.notes(episode.id))


@pytest.mark.parametrize("fault", [Fault("content", content="{not json"),
                                   Fault("content", content='{"subtask": 99}'),
                                   Fault("sleep", seconds=2.0)])
def test_bad_answers_and_timeouts_fall_back(server: FakeOllama, episode: Episode,
                                            fault: Fault) -> None:
    server.fault = always(fault)
    sem = fallback_for(vlm(server, timeout_s=0.2, retries=0, answer_attempts=2))
    t0 = time.monotonic()
    u = sem.update(episode, TASK, 5.0)
    assert u.source == "kinematic" and u.progress == 50.0
    assert time.monotonic() - t0 < 1.5
    kind = sem.log.events(episode.id)[0].kind
    assert kind == ("timeout" if fault.kind == "sleep" else "invalid_answer")


def test_deadline_sends_remaining_updates_to_the_fallback(server: FakeOllama,
                                                          episode: Episode) -> None:
    server.delay = 0.2
    sem = fallback_for(vlm(server, concurrency=1), deadline_s=0.5)
    t0 = time.monotonic()
    trace = sem.trace(episode, TASK, [1.0 + k for k in range(8)])
    assert time.monotonic() - t0 < 1.5
    sources = [u.source for u in trace]
    assert sources[0] == "vlm" and sources[-1] == "kinematic"
    assert 2 <= sources.count("vlm") <= 4
    assert "deadline" in {e.kind for e in sem.log.events(episode.id)}


def test_live_updates_while_recording_are_not_cut_by_the_deadline(
        server: FakeOllama, episode: Episode) -> None:
    server.answer, server.delay = answer_by_time, 0.1
    sem = fallback_for(vlm(server), deadline_s=0.25)
    recording = dataclasses.replace(episode, status=EpisodeState.RECORDING)
    live = [sem.update(recording, TASK, t) for t in (1.0, 2.5, 4.0, 5.5)]  # 0.4 s > 0.25
    assert [(u.subtask, u.source) for u in live] == [(1, "vlm"), (2, "vlm"), (2, "vlm"),
                                                     (3, "vlm")]
    assert sem.update(episode, TASK, 9.9).source == "vlm"  # finished: the clock starts
    time.sleep(0.3)
    assert sem.update(episode, TASK, 9.9).source == "kinematic"
    assert [e.kind for e in sem.log.events(episode.id)] == ["deadline"]
    sem.begin(episode)
    assert sem.update(episode, TASK, 9.9).source == "vlm"


def upd(t: float, p: float, source: str = "vlm") -> SemanticUpdate:
    return SemanticUpdate(t=t, progress=p, subtask=1, completion=p, source=source)  # type: ignore[arg-type]


def test_fusion_marks_sustained_disagreement_only() -> None:
    vlm_tr = [upd(2.5, 10), upd(5, 80), upd(7.5, 20), upd(10, 90), upd(12.5, 95), upd(15, 99)]
    kin_tr = [upd(t, p, "kinematic") for t, p in
              [(2.5, 12), (5, 30), (7.5, 25), (10, 40), (12.5, 50), (15, 95)]]
    fused, notes = fuse(vlm_tr, kin_tr)
    assert [u.confidence for u in fused] == ["high", "high", "high", "low", "low", "high"]
    assert [u.progress for u in fused] == [u.progress for u in vlm_tr]  # nothing replaced
    assert len(notes) == 1 and "10..12.5" in notes[0] and "both traces" in notes[0]


def test_fusion_with_one_trace_changes_nothing() -> None:
    tr = [upd(2.5, 10), upd(5, 80)]
    assert fuse(tr, []) == (tr, [])
    assert fuse(None, tr) == (tr, [])
    fused, notes = fuse(tr, [upd(2.5, 11, "kinematic"), upd(5, 79, "kinematic")])
    assert all(u.confidence == "high" for u in fused) and "agree" in notes[0]


@dataclass
class FakeBackends:
    semantic: Any = None
    feedback: Any = None
    kinematic: Any = None
    notes: list[str] = field(default_factory=list)


@dataclass
class Models:
    host: str | None = None
    vlm_model: str | None = "vlm-test"
    llm_model: str | None = "llm-test"


def test_selection_follows_health(server: FakeOllama) -> None:
    kin, template = StubKinematic(), object()
    good = HealthReport(host=server.url, reachable=True, version="1", models={
        "vlm-test": ModelHealth("vlm-test", True, vision=True),
        "llm-test": ModelHealth("llm-test", True)})
    b = select_model_backends(FakeBackends(kin, template), TASK, Models(server.host),
                              health=good)
    assert b.semantic.name == "vlm:vlm-test" and b.kinematic is kin
    assert isinstance(b.semantic.log, FallbackLog) and b.semantic.log is b.feedback.log
    assert b.feedback.name == "llm:llm-test" and b.feedback.fallback is template
    down = HealthReport(host="x", reachable=False, error="refused")
    b = select_model_backends(FakeBackends(kin, template), TASK, Models(), health=down)
    assert b.semantic is kin and b.feedback is template and len(b.notes) == 2
