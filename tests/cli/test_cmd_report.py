"""``dqaf-tui report``: the CLI end to end on a simulated task, with stored assessments
replaced by known values and decisions recorded, checked against hand calculations."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from analytics_fixtures import simulated_task

from dqaf_tui.cli import main
from dqaf_tui.store import Store

OPERATOR_EPISODES = [f"episode_000{i}" for i in range(1, 7)]


@pytest.fixture(scope="module")
def task_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return simulated_task(tmp_path_factory.mktemp("sim") / "pick", seed=3)


def report_json(task_dir: Path, state: Path, capsys, *extra: str) -> dict:
    assert main(["report", str(task_dir), "--state-dir", str(state), "--json", "--no-vlm",
                 *extra]) == 0
    return json.loads(capsys.readouterr().out)


def test_table_matches_the_stored_assessments(task_dir: Path, tmp_path: Path, capsys) -> None:
    state = tmp_path / "state"
    doc = report_json(task_dir, state, capsys)
    assert doc["assessed_now"] == 11 and doc["episodes"] == 11
    (row,) = doc["table"]                       # experts left out, no operator, no decision
    assert (row["operator"], row["task"], row["condition"], row["n"]) == \
        ("unknown", "pick_can", "unknown", 6)
    with Store.open(state) as store:
        reports = [store.latest_assessment(k) for k in OPERATOR_EPISODES]
    scores = np.array([a.score for a in reports])
    durations = np.array([a.report["episode"]["duration_s"] for a in reports])
    assert row["score"]["mean"] == pytest.approx(scores.mean())
    assert row["score"]["sem"] == pytest.approx(scores.std(ddof=1) / np.sqrt(6))
    assert row["completion_time_s"]["sem"] == pytest.approx(durations.std(ddof=1) / np.sqrt(6))
    assert row["success_rate_pct"] == pytest.approx(
        100 * sum(a.verdict == "pass" for a in reports) / 6)
    (curve,) = doc["curves"]
    assert curve["keys"] == OPERATOR_EPISODES   # first seen in discovery order
    assert curve["score_rolling"][-1] == pytest.approx(scores[-5:].mean())
    again = report_json(task_dir, state, capsys, "--include-experts")
    assert again["assessed_now"] == 0 and again["table"][0]["n"] == 11


KNOWN = {  # duration, score, major, verdict, decision (None or feedback_shown)
    "episode_0001": (30.0, 6.0, 3, "pass", True),
    "episode_0002": (40.0, 7.0, 2, "pass", True),
    "episode_0003": (50.0, 8.0, 1, "pass", True),
    "episode_0004": (20.0, 9.0, 0, "pass", False),
    "episode_0005": (25.0, 5.0, 4, "fail", None),
    "episode_0006": (35.0, 4.0, 5, "fail", None),
}


def install_known_values(state: Path) -> None:
    """Replace each operator episode's assessment by a copy with known numbers (same
    fingerprint, same thresholds: still current), name its operator, record decisions."""
    with Store.open(state) as store:
        for key, (duration, score, major, verdict, shown) in KNOWN.items():
            row = store.episode(key)
            store.upsert_episode(key, row.path, row.fingerprint, row.format, operator="ana")
            report = copy.deepcopy(store.latest_assessment(key).report)
            report["episode"]["duration_s"] = duration
            report["quality"]["score"] = score
            report["errors"]["major"] = major
            report["verdict"] = verdict
            store.add_assessment(key, report, row.fingerprint)
            if shown is not None:
                store.record_decision(key, "accept", operator="station", feedback_shown=shown)


def test_known_values_end_to_end(task_dir: Path, tmp_path: Path, capsys) -> None:
    state = tmp_path / "state"
    report_json(task_dir, state, capsys)
    install_known_values(state)
    doc = report_json(task_dir, state, capsys)
    assert doc["assessed_now"] == 0             # the stored assessments are used as they are
    rows = {r["condition"]: r for r in doc["table"]}
    assert [r["condition"] for r in doc["table"]] == ["feedback", "no_feedback", "unknown"]
    fb = rows["feedback"]
    # durations 30, 40, 50: s = 10, SEM = 10 / sqrt(3); scores 6, 7, 8 and major 3, 2, 1: s = 1
    assert fb["operator"] == "ana" and fb["n"] == 3
    assert fb["completion_time_s"]["mean"] == pytest.approx(40.0)
    assert fb["completion_time_s"]["sem"] == pytest.approx(5.7735027)
    assert (fb["score"]["mean"], fb["score"]["sem"]) == pytest.approx((7.0, 0.5773503))
    assert (fb["major_errors"]["mean"], fb["major_errors"]["sem"]) == \
        pytest.approx((2.0, 0.5773503))
    assert fb["success_rate_pct"] == 100.0
    nofb = rows["no_feedback"]
    assert nofb["n"] == 1 and nofb["score"] == {"mean": 9.0, "sem": None, "n": 1}
    unk = rows["unknown"]
    # durations 25, 35 -> SEM 5; scores 5, 4 -> SEM 0.5; both verdicts fail
    assert (unk["completion_time_s"]["mean"], unk["completion_time_s"]["sem"]) == \
        pytest.approx((30.0, 5.0))
    assert (unk["score"]["mean"], unk["score"]["sem"]) == pytest.approx((4.5, 0.5))
    assert unk["success_rate_pct"] == 0.0
    curves = {c["condition"]: c for c in doc["curves"]}
    assert curves["feedback"]["score_rolling"] == pytest.approx([6.0, 6.5, 7.0])
    assert curves["feedback"]["major_rolling"] == pytest.approx([3.0, 2.5, 2.0])
    assert curves["unknown"]["duration_s_rolling"] == pytest.approx([25.0, 30.0])

    assert main(["report", str(task_dir), "--state-dir", str(state), "--no-vlm"]) == 0
    text = capsys.readouterr().out
    assert "40.0 ± 5.8" in text and "7.00 ± 0.58" in text and "100.0 % (3/3)" in text
    assert "9.00 (n=1)" in text and "0.0 % (0/2)" in text
    assert "Learning curves: operator ana" in text and "▁" in text


def test_plots_are_written(task_dir: Path, tmp_path: Path, capsys) -> None:
    import matplotlib.image as mpimg

    plots = tmp_path / "plots"
    doc = report_json(task_dir, tmp_path / "state", capsys, "--plots", str(plots))
    assert sorted(Path(p).name for p in doc["plots"]) == ["learning_unknown.png",
                                                         "learning_unknown.svg"]
    assert mpimg.imread(plots / "learning_unknown.png").shape == (360, 1200, 4)


def test_matplotlib_is_imported_only_for_plots(task_dir: Path, tmp_path: Path) -> None:
    code = ("import sys; from dqaf_tui.cli import main; "
            f"rc = main(['report', {str(task_dir)!r}, '--state-dir', "
            f"{str(tmp_path / 'state')!r}, '--json', '--no-vlm']); "
            "print('MPL', 'matplotlib' in sys.modules, rc, file=sys.stderr)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, check=False)
    assert "MPL False 0" in done.stderr, done.stderr
