"""The LLM feedback writer and its template fallback, against a loopback Ollama-API server.

The server's answers are scripted, so these tests prove code paths: what the request
carries (the bounded schema, the evidence, score, trace summary and coaching), that the
items are validated and repaired from the templates, that there are never more items
than evidence, and that a failing model leaves the template feedback. They never show
that a model writes good advice.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from typing import Any

import pytest
from ollama_server import FakeOllama, Fault, always, closed_port

from dqaf_tui.llm.client import LlmError, OllamaClient
from dqaf_tui.llm.config import OllamaSettings
from dqaf_tui.llm.fallback import with_fallback
from dqaf_tui.llm.feedback import LlmFeedback
from dqaf_tui.report import (
    Assessment,
    EpisodeInfo,
    Evidence,
    Provenance,
    Quality,
    SemanticUpdate,
    ThresholdInfo,
)
from dqaf_tui.task import Task

PLAN = ["Reach the can", "Grasp the can", "Lift the can", "Release"]
TASK = Task(name="pick", description="Pick up the can.", plan=PLAN,
            coaching="Slow down before closing the hand.")


def assessment(n_evidence: int = 2) -> Assessment:
    ev = [Evidence(id="E1", kind="telemetry", metric="gripper_chatter", value=3.1,
                   threshold=1.2, status="exceed", severity="major", t_start=5.0, t_end=7.5,
                   subtask=2),
          Evidence(id="E2", kind="semantic", metric="backtracking", status="exceed",
                   severity="major", t_start=12.5, t_end=15.0, subtask=3)][:n_evidence]
    trace = [SemanticUpdate(t=2.5 * k, progress=min(100.0, 6.0 * k), subtask=1 + k // 3,
                            completion=50.0, source="vlm", anomaly=k == 6) for k in range(1, 9)]
    return Assessment(
        episode=EpisodeInfo(id="episode_0007", path="/rec/episode_0007", format="unitree_json",
                            duration_s=20.0, frames=600, fps=30.0, status="complete"),
        quality=Quality(score=6.5, telemetry_score=7.0), metrics={"gripper_chatter": 1.0},
        thresholds=ThresholdInfo(source="uncalibrated"), semantic_trace=trace, evidence=ev,
        verdict="fail", plan=PLAN, provenance=Provenance(version="test"))


def item(ids: list[str], subtask: int = 2, t0: float = 5.0, t1: float = 7.5,
         severity: str = "major") -> dict[str, Any]:
    return {"what": "The hand opened and closed repeatedly while grasping.",
            "subtask": subtask, "t_start": t0, "t_end": t1,
            "change": "Close the hand once, fully, and hold it.", "evidence": ids,
            "severity": severity}


@pytest.fixture(scope="module")
def fb_modules() -> tuple[Any, Any, Any]:
    """The validation and template modules this writer relies on."""
    from dqaf_tui.analysis.feedback import TemplateFeedback
    from dqaf_tui.analysis.feedback_validation import repair_feedback, validate_feedback

    return TemplateFeedback, validate_feedback, repair_feedback


@pytest.fixture
def server() -> Iterator[FakeOllama]:
    with FakeOllama() as s:
        yield s


def writer(host: str, **kw: Any) -> LlmFeedback:
    opts: dict[str, Any] = {"backoff_s": 0.01, "timeout_s": 5.0, **kw}
    return LlmFeedback(OllamaClient(OllamaSettings(host=host, llm_model="llm-test", **opts)))


def test_request_is_bounded_by_the_evidence(server: FakeOllama, fb_modules: Any) -> None:
    server.answer = lambda req: json.dumps({"items": [item(["E1"]), item(["E2"], 3, 12.5, 15)]})
    writer(server.host).write(assessment(), TASK)
    [req] = server.chat_requests()
    assert req["model"] == "llm-test" and req["options"]["temperature"] == 0
    items = req["format"]["properties"]["items"]
    assert (items["minItems"], items["maxItems"]) == (1, 2)
    props = items["items"]["properties"]
    assert props["evidence"]["items"]["enum"] == ["E1", "E2"]
    assert props["subtask"]["anyOf"][0]["enum"] == [1, 2, 3, 4]
    assert props["t_end"]["maximum"] == 20.0
    payload = json.loads(req["messages"][-1]["content"])
    assert [e["id"] for e in payload["evidence"]] == ["E1", "E2"]
    assert payload["coaching"] == TASK.coaching and payload["quality_score_0_10"] == 6.5
    assert payload["semantic_trace"]["anomalies_at_s"] == [15.0]
    assert "at most 2 item(s)" in req["messages"][0]["content"]


def test_valid_items_are_kept_and_marked_llm(server: FakeOllama, fb_modules: Any) -> None:
    _, validate, _ = fb_modules
    server.answer = lambda req: json.dumps(
        {"items": [item(["E1", "E1"]), item(["E2"], 3, 12.5, 15.0)]})
    a = assessment()
    out = writer(server.host).write(a, TASK)
    assert [i.source for i in out] == ["llm", "llm"]
    assert [i.evidence for i in out] == [["E1"], ["E2"]]
    assert out[1].where.subtask == 3 and out[1].where.t_start == 12.5
    assert validate(out, a) == []


def test_unknown_ids_are_rejected_then_template(server: FakeOllama, fb_modules: Any) -> None:
    template_cls, _, _ = fb_modules
    server.fault = always(Fault("content", content=json.dumps({"items": [item(["E9"])]})))
    llm = writer(server.host, answer_attempts=2)
    with pytest.raises(LlmError) as err:
        llm.write(assessment(), TASK)
    assert err.value.kind == "invalid_answer" and len(server.chat_requests()) == 2
    a = assessment()
    fb = with_fallback(llm, template_cls())
    out = fb.write(a, TASK)
    assert out == template_cls().write(a, TASK)
    assert fb.name_for(a.episode.id) == "template"
    assert "template feedback used" in fb.log.notes(a.episode.id)[0]


@pytest.mark.parametrize("bad", [item(["E1"], 2, 7.5, 5.0),     # window reversed
                                 item(["E1"], 2, 17.0, 19.0),    # far from its evidence
                                 item(["E1"], 2, 5.0, 7.5) | {"what": " "}])
def test_invalid_items_are_repaired_from_templates(server: FakeOllama, fb_modules: Any,
                                                   bad: dict[str, Any]) -> None:
    template_cls, validate, _ = fb_modules
    a = assessment()
    server.answer = lambda req: json.dumps({"items": [bad, item(["E2"], 3, 12.5, 15.0)]})
    llm = writer(server.host)
    out = llm.write(a, TASK)
    assert validate(out, a) == []
    template_e1 = next(i for i in template_cls().write(a, TASK) if "E1" in i.evidence)
    assert out[0] == template_e1 and out[0].source == "template"
    assert out[1].source == "llm" and out[1].evidence == ["E2"]
    assert len(llm.repairs[a.episode.id]) == 1
    assert "repaired" in llm.notes_for(a.episode.id)[0]


def test_never_more_items_than_evidence(server: FakeOllama, fb_modules: Any) -> None:
    a = assessment(1)
    two = {"items": [item(["E1"]), item(["E1"], 2, 5.5, 7.0)]}
    answers = iter([two, {"items": [item(["E1"])]}])
    server.answer = lambda req: json.dumps(next(answers))
    out = writer(server.host).write(a, TASK)
    reqs = server.chat_requests()
    assert reqs[0]["format"]["properties"]["items"]["maxItems"] == 1
    assert len(reqs) == 2 and "at most 1" in reqs[1]["messages"][-1]["content"]
    assert len(out) == 1 and out[0].source == "llm"


def test_item_cap_of_the_feedback_list(fb_modules: Any) -> None:
    a = assessment()
    many = [a.evidence[0].model_copy(update={"id": f"E{k}"}) for k in range(1, 9)]
    big = a.model_copy(update={"evidence": many})
    assert LlmFeedback(OllamaClient(OllamaSettings())).max_items(big) == 5


def test_no_evidence_one_item_at_most(server: FakeOllama, fb_modules: Any) -> None:
    a = assessment(0)
    server.answer = lambda req: json.dumps({"items": [
        {"what": "No problem was found in this episode.", "subtask": None, "t_start": 0.0,
         "t_end": 20.0, "change": "Keep the same pace.", "evidence": [], "severity": "minor"}]})
    out = writer(server.host).write(a, TASK)
    [req] = server.chat_requests()
    items = req["format"]["properties"]["items"]
    assert items["maxItems"] == 1 and items["items"]["properties"]["evidence"]["maxItems"] == 0
    assert "no evidence of a problem" in req["messages"][0]["content"]
    assert len(out) <= 1


def test_server_down_gives_template_feedback(fb_modules: Any) -> None:
    template_cls, _, _ = fb_modules
    a = assessment()
    fb = with_fallback(writer(f"127.0.0.1:{closed_port()}", retries=0), template_cls())
    assert fb.write(a, TASK) == template_cls().write(a, TASK)
    assert fb.log.events(a.episode.id)[0].kind == "unreachable"
    assert fb.name == "llm:llm-test" and fb.name_for(a.episode.id) == "template"


def test_nothing_over_a_threshold_opens_with_the_summary(server: FakeOllama,
                                                         fb_modules: Any) -> None:
    """With only a near risk the model must cite it (its schema asks for a citation),
    so the writer puts the template's positive summary first, as the template does."""
    _, validate, _ = fb_modules
    near = Evidence(id="E1", kind="telemetry", metric="ldlj", value=12.6, threshold=13.1,
                    status="near", severity="minor", t_start=5.0, t_end=7.5, subtask=2)
    a = assessment().model_copy(update={"evidence": [near], "verdict": "pass"})
    server.answer = lambda req: json.dumps({"items": [item(["E1"], severity="minor")]})
    out = writer(server.host).write(a, TASK)
    assert [i.source for i in out] == ["template", "llm"]
    assert out[0].evidence == [] and out[0].what.startswith("No problems found")
    assert "One came close to its limit" in out[0].what
    assert validate(out, a) == []
