"""The expert's moment beside an operator's moment (``analysis.reference_moment``): the
reference time the alignment matched, read from the real pipeline's kinematic trace of
a sample take; a captioned reference frame of the subtask for an update that has no
match (a VLM's); and why not, in words, without a reference."""

from __future__ import annotations

from pathlib import Path

from sample_assessments import SAMPLES, sample_assessment

from dqaf_tui.analysis.reference_moment import ReferenceMoment, matched_time, reference_moment
from dqaf_tui.report import SemanticUpdate


def test_the_matched_reference_time_of_a_kinematic_update() -> None:
    a = sample_assessment("episode_0001")
    update = a.semantic_trace[2]
    assert "matches the reference at" in update.rationale
    moment = reference_moment(a, update)
    assert isinstance(moment, ReferenceMoment)
    assert moment.episode == (SAMPLES / "experts" / "episode_0001").resolve()
    assert moment.how == "matched" and moment.t == matched_time(update)
    assert 0.0 <= moment.t <= 11.3


def test_an_update_without_a_match_takes_the_captioned_frame_of_its_subtask() -> None:
    a = sample_assessment("episode_0001")
    vlm = SemanticUpdate(t=5.0, progress=50.0, subtask=3, completion=50.0,
                         rationale="the can is lifted", source="vlm")
    moment = reference_moment(a, vlm)
    assert isinstance(moment, ReferenceMoment)
    assert moment.t == 4.2 and moment.how == "captioned, subtask 3"  # task.toml's frame


def test_no_reference_says_why(tmp_path: Path) -> None:
    a = sample_assessment("episode_0001")
    a.provenance.task_source = "defaults"
    assert reference_moment(a, a.semantic_trace[0]) == \
        "the task names no reference demonstration"
    assert reference_moment(a, None) == "no progress update to match"
    bare = tmp_path / "task.toml"
    bare.write_text('name = "pick_can"\n', encoding="utf-8")
    a.provenance.task_source = f"file:{bare}"
    assert isinstance(reference_moment(a, a.semantic_trace[0]), str)
