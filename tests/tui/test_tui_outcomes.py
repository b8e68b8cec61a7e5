"""What the station shows for each outcome of a take (issue 14, items 1, 4 and 7).

- a take that cannot be judged (a recording cut after a few frames, assessed for real)
  reads "cannot be judged: redo" in the header and the queue, without a score, and
  its evidence table opens on the item that says why;
- a take that could not be assessed at all shows its error (the beginning of it in
  the queue, all of it on the episode screen), is told once (not twice, not again at
  a restart) and can be marked for redo, while accepting it is refused in words;
- a passing take with major items reads "pass, N things to fix", a clean one PASS.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.console import Group
from tui_fakes import make_app, make_assessment, settle

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.report import Assessment, ErrorCounts
from dqaf_tui.screens.dialogs import RedoReasonPrompt
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.sources.unitree_json import read_unitree_episode
from dqaf_tui.task import Task
from dqaf_tui.verdict_style import VerdictLabel, clip, failure_text, verdict_label
from dqaf_tui.widgets.evidence_table import EvidenceTable
from dqaf_tui.widgets.feedback_panel import FeedbackPanel
from dqaf_tui.widgets.queue_table import QueueTable

SIZE = (120, 40)
SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"


def header(app: Any) -> str:
    return str(app.screen.query_one("#score").render())


def feedback(app: Any) -> str:
    content = app.screen.query_one(FeedbackPanel).content
    parts = content.renderables if isinstance(content, Group) else [content]
    return "\n".join(str(p) for p in parts)


def cells(app: Any, key: str) -> dict[str, str]:
    table = app.screen.query_one(QueueTable)
    return {col: str(table.get_cell(key, col))
            for col in ("state", "score", "verdict", "errors", "decision")}


def notices(app: Any, text: str) -> list[str]:
    return [n.message for n in app._notifications if text in n.message]


def truncated_take(folder: Path) -> Assessment:
    """The first sample episode cut after a few frames (the recorder killed), assessed
    by the real pipeline."""
    folder.mkdir(parents=True)
    raw = (SAMPLE / "episode_0001" / "data.json").read_bytes()
    (folder / "data.json").write_bytes(raw[:20_000])
    ep = read_unitree_episode(folder)
    assert 0 < ep.n_frames < 30 and ep.duration < 1.0
    return assess(ep, Task(name="pick_can", robot="g1_inspire"))


async def test_a_truncated_take_reads_cannot_be_judged_everywhere(tmp_path: Path) -> None:
    a = truncated_take(tmp_path / "cut" / "episode_0009")
    assert a.verdict_basis == "unmeasurable"
    app = make_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0009", state="aborted")
        app.engine.assess("episode_0009", a)
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)
        text = header(app)
        assert "CANNOT BE JUDGED: REDO" in text
        assert "q 0.0" not in text and "FAIL" not in text and "major" not in text
        assert feedback(app).count("MAJOR") == 1 and "cannot be judged" in feedback(app)
        selected = app.screen.query_one(EvidenceTable).selected
        assert selected is not None and selected.metric == "unusable_recording"
        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)
        row = cells(app, "episode_0009")
        assert row["verdict"] == "cannot judge: redo"
        assert row["score"] == "" and row["errors"] == ""


async def test_a_passing_take_with_major_items_says_what_is_left_to_fix(
        tmp_path: Path) -> None:
    def passing(key: str, major: int) -> Assessment:
        a = make_assessment(key, score=8.2)
        a.errors = ErrorCounts(major=major, minor=1)
        return a

    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        for key, a in (("e1", passing("e1", 1)), ("e2", passing("e2", 2)),
                       ("e3", passing("e3", 0)), ("e4", make_assessment("e4", score=3.0))):
            app.engine.discover(key, state="complete")
            app.engine.assess(key, a)
        await settle(pilot)
        assert [cells(app, k)["verdict"] for k in ("e1", "e2", "e3", "e4")] == \
            ["pass, 1 to fix", "pass, 2 to fix", "pass", "fail"]
        expected = {"e1": " PASS, 1 thing to fix ", "e2": " PASS, 2 things to fix ",
                    "e3": " PASS ", "e4": " FAIL "}
        for key, verdict in expected.items():
            app.open_episode(key)
            await settle(pilot)
            text = header(app)
            assert verdict in text, key
            assert "q 8.2/10" in text or key == "e4"
            assert "minor 1" in text and "undecided" in text
            assert ("major" in text) == (key in ("e3", "e4")), "the badge counts them"
            if key == "e3":
                assert "to fix" not in text
            await pilot.press("escape")
            await settle(pilot)


REASON = "holds no complete frame (data.json ends after its header)"


def fail(app: Any, key: str, reason: str) -> str:
    """The engine's report of a failed assessment: a state change and an error."""
    message = f"{app.engine.root / key}: {reason}"
    app.engine.set_state(key, "failed", message)
    app.engine.error(key, message)
    return message


async def test_a_failed_take_shows_its_error_and_can_be_marked_for_redo(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        message = fail(app, "episode_0001", REASON)
        await settle(pilot)
        assert notices(app, REASON) == [message], "told once, not once per event"
        cell = cells(app, "episode_0001")["verdict"]
        assert cell.startswith("holds no complete") and cell.endswith("…"), cell

        await pilot.press("a")  # nothing to accept: refused in words
        await settle(pilot)
        assert app.engine.store.current_decision("episode_0001") is None
        assert any("cannot be accepted" in n.message for n in app._notifications)

        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, EpisodeScreen)
        assert "FAILED" in header(app) and "holds no complete frame" in header(app)
        assert "no assessment yet" not in header(app)
        assert message in feedback(app), "the whole error, with the path"
        assert app.screen.check_action("redo", ()) is True

        await pilot.press("r")
        await settle(pilot)
        assert isinstance(app.screen, RedoReasonPrompt)
        await pilot.press(*"empty file", "enter")
        await settle(pilot)
        redo = app.engine.store.current_decision("episode_0001")
        assert redo is not None and (redo.action, redo.reason) == ("redo", "empty file")
        assert redo.assessment_id is None
        assert "REDO by ana" in header(app)
        await pilot.press("escape")
        await settle(pilot)
        assert "redo" in cells(app, "episode_0001")["decision"]


async def test_a_failure_already_recorded_is_not_told_again_at_a_restart(
        tmp_path: Path) -> None:
    app = make_app(tmp_path, auto_open=False)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        app.engine.discover("episode_0001", state="complete")
        fail(app, "episode_0001", REASON)
        await settle(pilot)
        assert len(notices(app, REASON)) == 1
    again = make_app(tmp_path, auto_open=False)
    async with again.run_test(size=SIZE) as pilot:
        await settle(pilot)
        assert "holds no complete" in cells(again, "episode_0001")["verdict"]
        again.engine.set_state("episode_0001", "complete")  # the engine retries it
        fail(again, "episode_0001", REASON)
        await settle(pilot)
        assert notices(again, REASON) == []
        assert "holds no complete" in cells(again, "episode_0001")["verdict"]
        fail(again, "episode_0001", "is not a regular file")  # a new error is told
        await settle(pilot)
        assert len(notices(again, "is not a regular file")) == 1


def words(verdict: str, major: int, basis: str = "telemetry") -> VerdictLabel:
    label = verdict_label(verdict, major, basis)
    assert label is not None
    return label


def test_verdict_words() -> None:
    assert words("fail", 2, "unmeasurable").short == "cannot judge: redo"
    assert not words("fail", 2, "unmeasurable").judged
    assert words("pass", 1).long == "PASS, 1 thing to fix"
    assert words("pass", 3).long == "PASS, 3 things to fix"
    assert (words("pass", 0).long, words("fail", 0).long) == ("PASS", "FAIL")
    assert verdict_label(None, None) is None


def test_failure_text_starts_with_what_is_wrong() -> None:
    folder = "/rec/pick/episode_1"
    assert failure_text(f"{folder}: holds no complete frame", folder) == \
        "holds no complete frame"
    assert failure_text(f"{folder}/data.json: is a directory, not a file", folder) == \
        "data.json: is a directory, not a file"
    # a sibling folder whose name starts the same is not this episode's path
    assert failure_text("/rec/pick/episode_10: is empty", folder) == \
        "/rec/pick/episode_10: is empty"
    assert failure_text(None) == "analysis failed"
    assert clip("holds no complete frame", 10) == "holds no …"
    assert clip("short", 10) == "short"
