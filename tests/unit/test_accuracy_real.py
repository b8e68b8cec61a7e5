"""Floors of the real-data accuracy figures (``accuracy_real``, ``bench/bench_accuracy.py``).

Calibrated on the 5 smoothest real episodes, references chosen among them, the 7 others
judged clean (as recorded, with long idle ends, slower, faster) and with defects. The
floors are those the product must hold on recordings its thresholds and references
were not made from; run with ``-s`` to see the figures.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from accuracy_real import Figures, Outcome, cases, figures, judge, setting

from dqaf_tui.sources.lerobot import read_lerobot_dataset

pytestmark = pytest.mark.realdata


@pytest.fixture(scope="module")
def outcomes(real_data_dir: Path) -> tuple[list[Outcome], list[str], list[str]]:
    episodes = list(read_lerobot_dataset(real_data_dir, robot_hint="g1_inspire"))
    s = setting(episodes)
    return judge(s, cases(s.judged)), [e.id for e in s.experts], [e.id for e in s.judged]


@pytest.fixture(scope="module")
def figs(outcomes) -> Figures:
    f = figures(outcomes[0])
    print(f"\n{f}")
    return f


def test_judged_episodes_calibrated_nothing(outcomes) -> None:
    out, experts, judged = outcomes
    assert len(experts) == 5 and len(judged) == 7 and not set(experts) & set(judged)
    for o in out:
        base = o.case.episode.id.split("+")[0]
        assert base in judged


def test_normal_operator_behaviour_is_never_major(figs: Figures, outcomes) -> None:
    assert figs.clean_n == 28
    assert figs.clean_without_major >= 0.9
    for o in outcomes[0]:
        if o.case.kind == "clean":  # idle ends are facts for curation, never errors
            assert not [e for e in o.majors if e.metric.startswith("idle")]
            assert o.report.trim is not None


def test_defects_are_found_in_their_window(figs: Figures) -> None:
    assert figs.telemetry_recall >= 0.95
    assert figs.recall["retrace"] >= 0.8
    assert figs.recall["cut"] == 1.0


def test_verdicts(figs: Figures) -> None:
    assert figs.incomplete_failed == 1.0
    assert figs.verdict_precision >= 0.9
    assert figs.verdict_recall >= 0.95
