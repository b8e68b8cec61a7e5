"""Subscores, the weighted score and the verdict, against hand calculations."""

from __future__ import annotations

import pytest

from dqaf_tui.analysis.score import (
    plan_completed,
    semantic_subscore,
    subscore,
    verdict,
    weighted_score,
)
from dqaf_tui.report import SemanticUpdate


def _u(t: float, p: float, i: int = 1) -> SemanticUpdate:
    return SemanticUpdate(t=t, progress=p, subtask=i, completion=0.0)


def test_subscore_is_one_below_threshold_zero_one_spread_beyond() -> None:
    assert subscore(0.5, 1.0, 0.5) == 1.0
    assert subscore(1.25, 1.0, 0.5) == pytest.approx(0.5)
    assert subscore(2.0, 1.0, 0.5) == 0.0
    assert subscore(None, 1.0, 0.5) is None
    assert subscore(float("nan"), 1.0, 0.5) is None


def test_weighted_score_skips_undefined_and_scales_to_ten() -> None:
    # (1*1 + 1*0.5 + 2*0.25) / (1 + 1 + 2) = 0.5 -> 5.0
    s = weighted_score({"a": 1.0, "b": 0.5, "c": None, "semantic": 0.25},
                       {"a": 1, "b": 1, "c": 1, "semantic": 2})
    assert s == pytest.approx(5.0)
    assert weighted_score({"a": None}, {}) == 10.0


def test_semantic_subscore_penalizes_regressions() -> None:
    mono = [_u(2.5, 20), _u(5, 60), _u(7.5, 100, 5)]
    assert semantic_subscore(mono) == pytest.approx(1.0)
    back = [_u(2.5, 40), _u(5, 20), _u(7.5, 80, 5)]  # drop of 20 points, ends at 80
    assert semantic_subscore(back) == pytest.approx(0.8 * 0.8)
    assert semantic_subscore([]) is None


def test_plan_completed_and_verdict() -> None:
    assert plan_completed([_u(1, 95, 5)], 5) is True
    assert plan_completed([_u(1, 95, 4)], 5) is False
    assert plan_completed([], 5) is None
    assert verdict(3, True) == "pass"
    assert verdict(4, True) == "fail"
    assert verdict(0, False) == "fail"
    assert verdict(0, None) == "pass"


def test_the_pass_limit_is_a_task_setting() -> None:
    from dqaf_tui.task import Task

    assert verdict(3, True) == "pass" and verdict(4, True) == "fail"
    assert verdict(1, True, max_major=0) == "fail" and verdict(0, True, max_major=0) == "pass"
    assert verdict(0, False, max_major=9) == "fail"       # an incomplete plan never passes
    strict = Task.model_validate({"name": "t", "analysis": {"max_major_for_pass": 0}})
    assert strict.analysis.max_major_for_pass == 0
    assert Task(name="t").analysis.max_major_for_pass == 3
