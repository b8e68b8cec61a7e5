"""The queue's filter finds rows by the words the queue shows for them, not only by the
stored values: "to fix" finds a pass with major items ("pass, 2 to fix"), "cannot
judge" an unmeasurable take, "cut off" a recording the recorder stopped writing,
"provisional" a take whose models' assessment is still to come."""

from __future__ import annotations

from typing import Any

from dqaf_tui.watch.provisional import PREFIX
from dqaf_tui.watch.queue_model import QueueModel, QueueRow


def _row(key: str, verdict: str, major: int, **report: Any) -> QueueRow:
    full = {"verdict_basis": "telemetry", "episode": {"status": "complete"},
            "provenance": {"notes": []}, **report}
    return QueueRow(key=key, task="pick", state="assessed", assessment_id=1, score=7.0,
                    verdict=verdict, major=major, minor=0, report=full)


def _shown(model: QueueModel, text: str) -> list[str]:
    model.filter_text = text
    return sorted(r.key for r in model.visible())


def test_the_filter_matches_the_words_of_the_verdict_column() -> None:
    model = QueueModel()
    model.put(_row("clean", "pass", 0))
    model.put(_row("fixes", "pass", 2))
    model.put(_row("short", "fail", 0, verdict_basis="unmeasurable"))
    model.put(_row("cut", "fail", 1, episode={"status": "aborted"}))
    model.put(_row("early", "pass", 0,
                   provenance={"notes": [f"{PREFIX} the models' assessment follows"]}))
    assert _shown(model, "to fix") == ["fixes"]
    assert _shown(model, "cannot judge") == ["short"]
    assert _shown(model, "cut off") == ["cut"]
    assert _shown(model, "provisional") == ["early"]
    assert _shown(model, "pass") == ["clean", "early", "fixes"]
    assert _shown(model, "undecided fixes") == ["fixes"]


def test_the_filter_words_follow_the_state_cell() -> None:
    """A take that failed on a later pass shows "✗ failed", not "✂ cut off", even if its
    last stored report was of a cut-off recording: "cut off" does not find it."""
    model = QueueModel()
    model.put(_row("cut", "fail", 1, episode={"status": "aborted"}))
    failed = _row("later", "fail", 1, episode={"status": "aborted"})
    model.put(QueueRow(**{**failed.__dict__, "state": "failed"}))
    assert _shown(model, "cut off") == ["cut"]
