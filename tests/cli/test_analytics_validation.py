"""Validation against labels: confusion matrix, cause agreement, and the command on the
simulator's labelled episodes checked against the labels and the stored verdicts."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from analytics_fixtures import simulated_task

from dqaf_tui.analytics.validation import (
    PAPER,
    Cause,
    cause_result,
    confusion,
    read_labels,
    window_iou,
)
from dqaf_tui.cli import main
from dqaf_tui.errors import UsageError
from dqaf_tui.simulate import read_labels as sim_read_labels
from dqaf_tui.store import Store


def test_confusion_matrix_by_hand() -> None:
    pairs = [("bad", True), ("bad", True), ("bad", False), ("good", True),
             ("good", False), ("good", False), ("good", False), ("bad", True)]
    c = confusion(pairs)
    assert (c.tp, c.fp, c.fn, c.tn) == (3, 1, 1, 3)
    assert c.recall == pytest.approx(75.0)
    assert c.precision == pytest.approx(75.0)
    assert c.accuracy == pytest.approx(75.0)
    none = confusion([("good", False)])
    assert none.recall is None and none.precision is None and none.accuracy == 100.0


def test_paper_reference_figures() -> None:
    assert PAPER.tp + PAPER.fn == 28 and PAPER.fp + PAPER.tn == 72
    assert round(PAPER.recall, 1) == 85.7 and round(PAPER.precision, 1) == 92.3


def test_window_iou_by_hand() -> None:
    assert window_iou((2.0, 6.0), [(4.0, 8.0)]) == pytest.approx(2 / 6)
    # overlapping items merge: union [3, 7]; W = [2, 6]: 3 / 5
    assert window_iou((2.0, 6.0), [(3.0, 5.0), (4.0, 7.0)]) == pytest.approx(3 / 5)
    assert window_iou((2.0, 6.0), []) == 0.0
    assert window_iou((2.0, 6.0), [(2.0, 6.0)]) == pytest.approx(1.0)


def ev(metric: str, t0: float, t1: float, severity: str = "major", ident: str = "E1") -> dict:
    return {"id": ident, "metric": metric, "severity": severity, "t_start": t0, "t_end": t1}


def test_cause_found_only_by_major_evidence_of_its_metric_in_its_window() -> None:
    stall = Cause("stall", 2.0, 6.0)
    assert cause_result(stall, [ev("static_fraction", 4, 8)])["found"]
    assert cause_result(stall, [ev("stall", 5, 9)])["found"]
    assert not cause_result(stall, [ev("static_fraction", 4, 8, "minor")])["found"]
    assert not cause_result(stall, [ev("ldlj", 4, 8)])["found"]
    assert not cause_result(stall, [ev("static_fraction", 6, 8)])["found"]  # only touches
    r = cause_result(stall, [ev("static_fraction", 4, 8, ident="E2"),
                             ev("static_fraction", 10, 12, ident="E3")])
    assert r["evidence"] == ["E2"] and r["iou"] == pytest.approx(2 / 6)
    assert cause_result(Cause("backtrack", 1, 3), [ev("progress_drop", 2, 4)])["found"]
    assert cause_result(Cause("incomplete", 8, 8), [ev("incomplete", 7.5, 9)])["found"]
    assert cause_result(Cause("jerk", None, None), [ev("ldlj", 20, 22)])["found"]
    assert cause_result(Cause("jerk", None, None), [ev("ldlj", 20, 22)])["iou"] is None
    assert not cause_result(Cause("mystery", 0, 9), [ev("ldlj", 0, 9)])["found"]
    assert cause_result(stall, [])["iou"] == 0.0


def test_labels_reader(tmp_path: Path) -> None:
    f = tmp_path / "labels.csv"
    f.write_text("episode,label,cause,t_start,t_end\nep_1,bad,stall,1,2\nep_1,bad,jerk,3,4\n"
                 "ep_2,good,,,\n")
    labels = read_labels(f)
    assert [(lab.episode, lab.label, len(lab.causes)) for lab in labels] == [
        ("ep_1", "bad", 2), ("ep_2", "good", 0)]
    assert labels[0].causes[1] == Cause("jerk", 3.0, 4.0)
    f.write_text("episode,label\nep_1,bad\nep_1,good\n")
    with pytest.raises(UsageError, match="both"):
        read_labels(f)
    f.write_text("episode,verdict\nep_1,bad\n")
    with pytest.raises(UsageError, match="columns"):
        read_labels(f)
    f.write_text("episode,label\nep_1,meh\n")
    with pytest.raises(UsageError, match="good"):
        read_labels(f)


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulated_task(tmp_path_factory.mktemp("sim") / "pick", seed=11)


def expected(task_dir: Path, state: Path) -> dict[str, tuple[int, int, int, int]]:
    """(TP, FP, FN, TN) per criterion from labels.csv and the store, independently."""
    labels = {}
    for row in sim_read_labels(task_dir / "labels.csv"):
        labels[row["episode"]] = row["label"]
    counts = {"verdict": [0, 0, 0, 0], "major": [0, 0, 0, 0]}
    with Store.open(state) as store:
        for episode, label in labels.items():
            a = store.latest_assessment(episode)   # key = folder relative to DIR
            for name, flag in (("verdict", a.verdict == "fail"), ("major", a.major > 0)):
                cell = {(True, True): 0, (False, True): 1, (True, False): 2,
                        (False, False): 3}[(label == "bad", flag)]
                counts[name][cell] += 1
    return {k: tuple(v) for k, v in counts.items()}


def test_validate_command_matches_labels_and_stored_verdicts(
        task_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    state = tmp_path / "state"
    argv = ["validate", str(task_dir), "--labels", str(task_dir / "labels.csv"),
            "--no-vlm", "--state-dir", str(state)]
    assert main([*argv, "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert not (task_dir / ".dqaf").exists()        # the store went to --state-dir
    assert res["n_labelled"] == res["n_matched"] == 6 and res["missing"] == []
    want = expected(task_dir, state)
    for name, (tp, fp, fn, tn) in want.items():
        got = res["criteria"][name]
        assert (got["tp"], got["fp"], got["fn"], got["tn"]) == (tp, fp, fn, tn)
        assert got["recall_pct"] == pytest.approx(100 * tp / (tp + fn))
        assert got["precision_pct"] == (pytest.approx(100 * tp / (tp + fp)) if tp + fp
                                        else None)
    assert res["primary"] == res["criteria"]["verdict"]
    assert res["paper"]["recall_pct"] == pytest.approx(100 * 24 / 28)
    # every labelled cause is listed with its window; found causes name their evidence
    causes = res["causes"]
    assert causes["n"] == 4 and len(causes["items"]) == 4
    assert all(bool(c["evidence"]) == c["found"] for c in causes["items"])
    assert causes["found"] == sum(c["found"] for c in causes["items"])

    assert main([*argv, "--flag", "major"]) == 0
    text = capsys.readouterr().out
    tp, fp, fn, _ = want["major"]
    assert f"recall {100 * tp / (tp + fn):.1f} %" in text
    assert "paper recall 85.7 %" in text and "precision 92.3 %" in text
    assert "any major error" in text and "Cause agreement" in text


def test_validate_reports_unmatched_labels(task_dir: Path, tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    labels = tmp_path / "labels.csv"   # a labels file elsewhere: its episodes are not found
    labels.write_text("episode,label\nepisode_0001,bad\n")
    code = main(["validate", str(task_dir), "--labels", str(labels), "--no-vlm",
                 "--state-dir", str(tmp_path / "state")])
    assert code == 1
    assert "none of the 1 labelled episodes" in capsys.readouterr().err
