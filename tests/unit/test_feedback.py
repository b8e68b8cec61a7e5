"""Template feedback (priority, citations, wording) and the feedback validator/repair."""

from __future__ import annotations

import pytest

from dqaf_tui.analysis.feedback import (
    TemplateFeedback,
    action_of,
    coaching_tip,
    object_of,
    step_text,
)
from dqaf_tui.analysis.feedback_validation import repair_feedback, validate_feedback
from dqaf_tui.report import (
    Assessment,
    EpisodeInfo,
    Evidence,
    FeedbackItem,
    FeedbackWhere,
    Provenance,
    Quality,
    SemanticUpdate,
    ThresholdInfo,
)
from dqaf_tui.task import Task

PLAN = ["Reach the can with the right hand", "Grasp the can", "Lift the can",
        "Put the can back down", "Release it and retract the arm"]
COACHING = ("Move smoothly and steadily, never in jolts. Close the hand once around the "
            "can and wait for the grip. If the grasp fails, re-approach from close by "
            "instead of going back to the start.")
TASK = Task(name="pick", plan=PLAN, coaching=COACHING, description="Pick up the can.")


def ev(id_: str, metric: str, t0: float, t1: float, subtask: int | None = 2,
       value: float | None = 1.0, threshold: float | None = 0.5, status: str = "exceed",
       severity: str = "major", kind: str = "telemetry", detail: str = "") -> Evidence:
    return Evidence(id=id_, kind=kind, metric=metric, value=value, threshold=threshold,  # type: ignore[arg-type]
                    status=status, severity=severity, t_start=t0, t_end=t1,  # type: ignore[arg-type]
                    subtask=subtask, detail=detail)


def assessment(evidence: list[Evidence], plan: list[str] | None = None,
               duration: float = 20.0, trace: list[SemanticUpdate] | None = None,
               completed: bool | None = None) -> Assessment:
    return Assessment(
        episode=EpisodeInfo(id="ep", path="ep", format="unitree_json", duration_s=duration,
                            frames=int(duration * 30), fps=30.0, status="complete"),
        quality=Quality(score=8.0, telemetry_score=8.0), metrics={},
        thresholds=ThresholdInfo(source="uncalibrated"), evidence=evidence,
        semantic_trace=trace or [], verdict="pass", plan=PLAN if plan is None else plan,
        plan_completed=completed, provenance=Provenance(version="test"))


def mixed() -> list[Evidence]:
    """Eight items of every tier, deliberately out of order."""
    return [
        ev("E1", "ldlj", 0.0, 2.5, 1, 7.5, 8.0, "near", "minor"),
        ev("E2", "gripper_chatter", 5.0, 7.5, 2, 3.2, 1.2),
        ev("E3", "static_fraction", 7.5, 10.0, 3, 0.5, 0.4, "exceed", "minor"),
        ev("E4", "stall", 8.0, 14.0, 3, 6.0, 5.0, kind="semantic"),
        ev("E5", "action_saturation", 10.0, 12.5, 3, 0.05, 0.056, "near", "minor"),
        ev("E6", "incomplete", 17.5, 20.0, 4, 70.0, 90.0, kind="semantic"),
        ev("E7", "ldlj", 12.5, 15.0, 4, 9.5, 10.0, "near", "minor"),
        ev("E8", "ldlj", 2.5, 7.5, 1, 14.0, 8.0),
    ]


def test_items_follow_the_priority_order_and_cite_existing_evidence() -> None:
    a = assessment(mixed())
    items = TemplateFeedback().write(a, TASK)
    assert [i.evidence for i in items] == [["E6"], ["E4"], ["E8"], ["E2"], ["E3"]]
    assert [i.severity for i in items] == ["major", "major", "major", "major", "minor"]
    assert validate_feedback(items, a) == []
    for i in items:
        e = a.evidence_by_id()[i.evidence[0]]
        assert (i.where.t_start, i.where.t_end, i.where.subtask) == (e.t_start, e.t_end,
                                                                      e.subtask)
        assert i.source == "template" and i.what and i.change


def test_major_items_come_before_minor_ones_whatever_their_tier() -> None:
    """A minor regression (read from the kinematic trace alone) is semantic, a tier
    above the violations; a take that passes with major items lists those first."""
    a = assessment([
        ev("E1", "backtracking", 2.0, 4.0, 1, None, None, severity="minor", kind="semantic"),
        ev("E2", "gripper_chatter", 5.0, 7.5, 2, 3.2, 1.2),
        ev("E3", "static_fraction", 7.5, 10.0, 3, 0.5, 0.4, "exceed", "minor"),
        ev("E4", "ldlj", 10.0, 12.5, 4, 14.0, 8.0),
    ])
    items = TemplateFeedback().write(a, TASK)
    assert [i.evidence for i in items] == [["E2"], ["E4"], ["E1"], ["E3"]]
    assert [i.severity for i in items] == ["major", "major", "minor", "minor"]
    assert validate_feedback(items, a) == []


def test_near_risks_come_last_one_item_per_metric() -> None:
    a = assessment([e for e in mixed() if e.status == "near"])
    summary, *items = TemplateFeedback().write(a, TASK)
    # nothing is over a threshold: the positive summary comes first and says so
    assert summary.evidence == [] and summary.what.startswith("No problems found")
    assert "2 came close to their limits: margins to keep, below" in summary.what
    # ldlj: 9.5 vs 10 (5 % below) is its closest (7.5 vs 8 is 6 %), and closer than
    # saturation 0.05 vs 0.056 (11 %)
    assert [i.evidence for i in items] == [["E7"], ["E5"]]
    assert (items[0].where.t_start, items[0].where.t_end) == (12.5, 15.0)
    assert all(i.severity == "minor" for i in [summary, *items])
    assert "close to the limit" in items[0].what and items[0].change.startswith("To keep")
    assert "jerky" not in items[0].what and "smooth enough, but only just" in items[0].what
    assert validate_feedback([summary, *items], a) == []


def test_a_value_and_its_limit_never_read_the_same() -> None:
    """13.116 against 13.1 is over the limit: the text must not say "13.1 (limit
    13.1)"; 13.08, close below it, must not read "13.1, close to the limit of 13.1"."""
    over, close = (TemplateFeedback().write(assessment([ev("E1", "ldlj", 5.0, 7.5, 3, v,
                                                           13.1, *status)]), TASK)
                   for v, status in ((13.116, ("exceed", "minor")),
                                     (13.08, ("near", "minor"))))
    assert "13.12 (limit 13.10)" in over[0].what, over[0].what
    assert "13.08, close to the limit of 13.10" in close[1].what, close[1].what


def test_at_most_five_items() -> None:
    evs = [ev(f"E{k}", "gripper_chatter", 2.5 * k, 2.5 * k + 2.5, 2) for k in range(1, 8)]
    items = TemplateFeedback().write(assessment(evs), TASK)
    assert len(items) == 5 and [i.evidence[0] for i in items] == ["E1", "E2", "E3", "E4", "E5"]


def test_a_clean_episode_gets_one_positive_summary() -> None:
    a = assessment([], completed=True, duration=14.2)
    (item,) = TemplateFeedback().write(a, TASK)
    assert item.evidence == [] and item.severity == "minor"
    assert (item.where.subtask, item.where.t_start, item.where.t_end) == (None, 0.0, 14.2)
    assert "No problems" in item.what and "plan was completed" in item.what
    assert validate_feedback([item], a) == []


def test_wording_is_specific_to_metric_step_and_numbers() -> None:
    a = assessment([ev("E1", "gripper_chatter", 12.5, 17.5, 2, 1.6, 0.5)])
    (item,) = TemplateFeedback().write(a, TASK)
    assert item.what.startswith('Between 12.5 s and 17.5 s, during "grasp the can", the hand')
    assert "8 times" in item.what and "1.60 per second" in item.what and "0.50" in item.what
    assert item.change.startswith("Close the hand once, fully, when the fingers surround "
                                  "the can; wait for the grip before lifting.")
    assert "while grasp" not in item.what
    lift = TemplateFeedback().write(assessment([ev("E1", "gripper_chatter", 12.5, 17.5, 3)]),
                                    TASK)[0]
    assert 'during "lift the can"' in lift.what and lift.change != item.change


@pytest.mark.parametrize(("metric", "value", "threshold", "numbers"), [
    ("action_saturation", 0.12, 0.05, ["12 %", "5 %"]),
    ("ldlj", 11.3, 9.0, ["11.3", "9.0"]),
    ("gripper_chatter", 2.0, 1.0, ["2.00 per second", "1.00"]),
    ("static_fraction", 0.45, 0.3, ["45 %", "30 %"]),
    ("stall", 6.5, 5.0, ["6.5 s", "5 s"]),
    ("backtracking", 23.0, None, ["23 progress points"]),
    ("progress_drop", 15.0, 10.0, ["15 points"]),
    ("incomplete", 62.0, 90.0, ["62 %", '"release it and retract the arm"']),
])
def test_every_metric_has_its_own_wording(metric: str, value: float,
                                          threshold: float | None, numbers: list[str]) -> None:
    kind = "semantic" if metric in ("stall", "backtracking", "progress_drop",
                                    "incomplete") else "telemetry"
    trace = [SemanticUpdate(t=t, progress=p, subtask=i, completion=0.0)
             for t, p, i in ((5.0, 55, 3), (7.5, 30, 2), (10.0, 60, 3))]
    e = ev("E1", metric, 5.0, 10.0, 3, value, threshold, kind=kind)
    (item,) = TemplateFeedback().write(assessment([e], trace=trace), TASK)
    for n in numbers:
        assert n in item.what, (n, item.what)
    assert "Compare this part" not in item.change
    if metric == "backtracking":
        assert 'from "lift the can" to "grasp the can"' in item.what


def test_coaching_sentences_are_matched_and_quoted_once() -> None:
    a = assessment([ev("E1", "ldlj", 0.0, 2.5, 1, 12.0, 8.0),
                    ev("E2", "gripper_chatter", 5.0, 7.5, 2, 3.0, 1.0),
                    ev("E3", "ldlj", 10.0, 12.5, 3, 12.0, 8.0)])
    items = TemplateFeedback().write(a, TASK)
    assert items[0].change.endswith("Move smoothly and steadily, never in jolts.")
    assert items[1].change.endswith("Close the hand once around the can and wait for the grip.")
    assert "Move smoothly" not in items[2].change


def test_an_unrelated_coaching_sentence_is_not_quoted() -> None:
    task = Task(name="pick", plan=PLAN, coaching="Move smoothly and steadily. Keep the can "
                "upright while reaching.")
    (item,) = TemplateFeedback().write(
        assessment([ev("E1", "static_fraction", 0.0, 2.5, 1, 0.9, 0.8)]), task)
    assert "smoothly" not in item.change and "upright" not in item.change
    (smooth,) = TemplateFeedback().write(assessment([ev("E1", "ldlj", 0.0, 2.5, 1)]), task)
    assert smooth.change.endswith("Move smoothly and steadily.")


@pytest.mark.parametrize(("kind", "sentence"), [
    ("backtracking", "Do not stop halfway"),
    ("progress_drop", "Do not stop halfway"),
    ("stall", "Do not stop halfway"),
    ("incomplete", "Do not stop halfway"),
    ("static_fraction", "Do not stop halfway"),
    ("ldlj", "Move in one smooth motion"),
    ("gripper_chatter", "Close the hand once"),
    ("action_saturation", "If the arm stops following you"),
    ("idle_lead_out", "Open the hand and bring the arm back to rest"),
    ("idle_lead_in", ""),
    ("unusable_recording", ""),
])
def test_each_fault_gets_the_coaching_sentence_about_it(kind: str, sentence: str) -> None:
    """The sample task's coaching uses "back", "again" and "recording" in sentences
    about other faults (a joint limit, the grip, the end of a take): a backtrack is
    coached with the redo sentence, not the grip's "...on the table again", and an
    unusable recording with none rather than "stop the recording"."""
    from dqaf_tui.simulate.taskfile import COACHING as SAMPLE_COACHING

    tip = coaching_tip(SAMPLE_COACHING, kind, PLAN[0], set())
    assert tip.startswith(sentence) if sentence else tip == "", (kind, tip)


def test_without_a_plan_no_subtask_is_named() -> None:
    a = assessment([ev("E1", "ldlj", 0.0, 2.5, 1, 12.0, 8.0)], plan=[])
    (item,) = TemplateFeedback().write(a, Task(name="bare"))
    assert item.where.subtask is None and "during" not in item.what
    assert validate_feedback([item], a) == []


def test_step_wording_functions() -> None:
    assert step_text("Grasp the can.") == "grasp the can"
    assert step_text("LED check") == "LED check"
    assert [action_of(s) for s in PLAN] == ["reach", "grasp", "carry", "place", "release"]
    assert object_of("Release it and retract the arm", "Pick up the yellow bottle on the "
                     "table.") == "the yellow bottle"
    assert object_of("Wave") == "the object"


# --- validation and repair ------------------------------------------------------------

def good() -> tuple[Assessment, list[FeedbackItem]]:
    a = assessment(mixed()[:4])
    return a, TemplateFeedback().write(a, TASK)


def _with(item: FeedbackItem, **where: object) -> FeedbackItem:
    return item.model_copy(update={"where": item.where.model_copy(update=where)})


@pytest.mark.parametrize(("change", "problem"), [
    (lambda i: i.model_copy(update={"evidence": ["E9"]}), "unknown evidence id 'E9'"),
    (lambda i: i.model_copy(update={"evidence": []}), "cites no evidence"),
    (lambda i: _with(i, t_start=9.0, t_end=3.0), "starts after it ends"),
    (lambda i: _with(i, t_start=-2.0), "outside the episode"),
    (lambda i: _with(i, t_end=25.0), "outside the episode"),
    (lambda i: _with(i, t_start=18.0, t_end=19.5), "does not overlap its evidence"),
    (lambda i: _with(i, subtask=6), "outside the plan"),
    (lambda i: _with(i, subtask=0), "outside the plan"),
    (lambda i: i.model_copy(update={"what": " "}), "empty 'what'"),
])
def test_the_validator_catches_each_kind_of_invalid_item(change, problem: str) -> None:  # type: ignore[no-untyped-def]
    a, items = good()
    assert validate_feedback(items, a) == []
    bad = [*items[:1], change(items[1]), *items[2:]]
    problems = validate_feedback(bad, a)
    assert len(problems) >= 1 and all(p.startswith("item 2") for p in problems)
    assert any(problem in p for p in problems), problems


def test_the_validator_checks_the_list() -> None:
    a, items = good()
    assert any("at most 4" in p for p in validate_feedback([*items, items[0]], a))
    assert validate_feedback([], a) == ["no feedback items"]
    empty = assessment([])
    summary = TemplateFeedback().write(empty, TASK)
    assert validate_feedback(summary * 2, empty) == ["2 items, at most 1 allowed "
                                                     "(0 evidence items, cap 5)"]
    bare = assessment([ev("E1", "ldlj", 0, 2.5, None)], plan=[])
    item = TemplateFeedback().write(bare, Task(name="bare"))[0]
    assert any("outside the plan" in p for p in validate_feedback([_with(item, subtask=1)],
                                                                   bare))


def test_repair_keeps_valid_items_and_replaces_invalid_ones() -> None:
    a, items = good()
    written = [i.model_copy(update={"source": "llm", "what": f"model wording {k}"})
               for k, i in enumerate(items)]
    broken = [written[0], _with(written[1], t_end=99.0),
              written[2].model_copy(update={"evidence": ["E7"]}),
              written[3], written[0]]                  # the last is a duplicate
    fixed = repair_feedback(broken, a, TemplateFeedback(), TASK)
    assert validate_feedback(fixed, a) == []
    assert fixed[0] == written[0] and fixed[-1] == written[3]   # valid ones untouched
    assert fixed[1] == items[1]                                # same evidence, template
    assert fixed[2].source == "template" and fixed[2].evidence == items[2].evidence
    assert len(fixed) == 4


def test_repair_never_returns_nothing() -> None:
    empty = assessment([])
    bad = FeedbackItem(what="x", change="y", where=FeedbackWhere(t_start=5.0, t_end=1.0))
    (fixed,) = repair_feedback([bad], empty, TemplateFeedback())
    assert fixed.evidence == [] and fixed.source == "template"
    a, items = good()
    assert repair_feedback([], a, TemplateFeedback(), TASK) == items


def test_a_cut_off_recording_is_not_blamed_on_the_operator() -> None:
    """An unterminated file (the recorder stopped writing: ``aborted``) that ends
    mid-task: the feedback says the recording is cut off and to redo it, without the
    advice to finish the task or the task's coaching on stopping early."""
    from dqaf_tui.simulate.taskfile import COACHING as SAMPLE_COACHING

    coaching = TASK.model_copy(update={"coaching": SAMPLE_COACHING})
    evidence = [ev("E1", "incomplete", 5.0, 6.3, 3, 58.0, 90.0, kind="semantic")]
    finished = TemplateFeedback().write(assessment(evidence, duration=6.3), coaching)[0]
    cut = assessment(evidence, duration=6.3)
    cut = cut.model_copy(update={"episode": cut.episode.model_copy(
        update={"status": "aborted"})})
    item = TemplateFeedback().write(cut, coaching)[0]
    assert finished.what.startswith("The task was not finished")
    assert finished.change.startswith("Carry on through the last step")
    assert finished.change.endswith("Do not stop halfway to think; if a step goes wrong, "
                                    "finish the episode and redo it.")
    assert item.what.startswith('The recording is cut off: it ends during "lift the can" '
                                "at 58 % progress")
    assert item.change.startswith("Redo the take.")
    assert "Carry on" not in item.change and "Do not stop halfway" not in item.change
    assert item.evidence == ["E1"] and item.severity == "major"


def test_saturation_names_the_joints_at_their_limits_and_advises_on_them() -> None:
    """The advice follows the joints the evidence names, not the kind of step: wrists
    at their stops during a put-down are no reason to "bend the elbow"."""
    from dqaf_tui.analysis.evidence import with_joints

    wrists = with_joints(ev("E1", "action_saturation", 5.0, 10.0, 4, 0.116, 0.01),
                         [("kRightWristYaw", 2.4), ("kRightWristPitch", 2.3)])
    (item,) = TemplateFeedback().write(assessment([wrists]), TASK)
    assert "the right wrist yaw (2.4 s) and the right wrist pitch (2.3 s) were at their " \
           "limits" in item.what, item.what
    assert "12 % of the arm joints' time (limit 1 %)" in item.what, item.what
    assert "wrist" in item.change and "elbow" not in item.change, item.change
    elbow = with_joints(ev("E1", "action_saturation", 5.0, 10.0, 4, 0.05, 0.01),
                        [("kLeftElbow", 1.2)])
    (item,) = TemplateFeedback().write(assessment([elbow]), TASK)
    assert "the left elbow (1.2 s) was at its limit" in item.what, item.what
    assert item.change.startswith("Keep the robot's elbow off its stop"), item.change
    plain = ev("E1", "action_saturation", 5.0, 10.0, 4, 0.05, 0.01)  # an older report
    (item,) = TemplateFeedback().write(assessment([plain]), TASK)
    assert "were at a joint limit 5 % of the time (limit 1 %)" in item.what, item.what


def test_the_sample_saturation_take_is_told_which_joints_and_what_to_do() -> None:
    """``sample_episodes/pick_can/episode_0005`` pins two right wrist joints at their URDF
    limits while lifting (``labels.csv``): its report names them and coaches the wrist."""
    from sample_assessments import sample_assessment

    a = sample_assessment("episode_0005")
    (e,) = [e for e in a.evidence if e.metric == "action_saturation"]
    assert "at a limit: right wrist" in e.detail, e.detail
    (item,) = [f for f in a.feedback if e.id in f.evidence]
    assert "right wrist" in item.what and "wrist" in item.change, item
    assert "elbow" not in item.change, item.change


def test_review_edge_cases_of_the_wording() -> None:
    """A joint that only touched its limit reads "<0.1 s"; a run over several segments
    quotes no switch count (its value is the worst segment's rate); a summary with
    nothing listed below it promises nothing below; "don't stop" is "do not stop"."""
    from dqaf_tui.analysis.evidence import joints_of, with_joints

    touch = with_joints(ev("E1", "action_saturation", 5.0, 7.5, 3, 0.02, 0.01),
                        [("kRightWristYaw", 1 / 30)])
    assert joints_of(touch.detail) == [("right wrist yaw", 0.0)]
    (item,) = TemplateFeedback().write(assessment([touch]), TASK)
    assert "the right wrist yaw (<0.1 s) was at its limit" in item.what, item.what
    run = ev("E1", "gripper_chatter", 2.5, 12.5, 2, 3.2, 0.8).model_copy(
        update={"segments": [1, 2, 3, 4]})
    (item,) = TemplateFeedback().write(assessment([run]), TASK)
    assert "times" not in item.what and "in its worst segment" in item.what, item.what
    near = assessment([ev("E1", "ldlj", 0.0, 2.5, 1, 12.5, 13.1, "near", "minor")])
    (only,) = TemplateFeedback(max_items=1).write(near, TASK)
    assert only.what.startswith("No problems found") and "below" not in only.what
    tip = coaching_tip("Keep a steady pace. Don't stop between steps.", "static_fraction",
                       PLAN[0], set())
    assert tip == "Don't stop between steps.", tip
