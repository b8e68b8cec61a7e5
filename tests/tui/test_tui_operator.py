"""The operator progress screen over a real store filled with known assessments.

ana has twelve pick_can episodes with known scores, durations and major evidence, one
handover episode and one expert episode (never counted); ben has two pick_can
episodes; cara has none. Every number checked below is worked out by hand from these.
"""

from __future__ import annotations

import statistics
from pathlib import Path

from tui_fakes import FixedClock, make_app, make_assessment, settle

from dqaf_tui.keymap import parse_keymap
from dqaf_tui.report import Assessment, ErrorCounts, Evidence, FeedbackItem, FeedbackWhere
from dqaf_tui.screens.help import HelpScreen
from dqaf_tui.screens.operator import OperatorScreen
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.store import Store
from dqaf_tui.widgets.operator_chart import score_dots

SIZE = (80, 24)
ROOT = Path("/station/recordings")
SCORES = [3.0, 4.0, 5.0, 5.5, 6.0, 7.5, 6.5, 8.0, 7.0, 8.5, 9.0, 6.0]
"""ana's pick_can scores, episode 1..12; a score of 7 or more passes (5 of 12)."""
CHATTER, LDLJ = "gripper_chatter", "ldlj"
MAJORS = {1: [(CHATTER, 2), ("static_fraction", 1)], 2: [(CHATTER, 2), ("static_fraction", 1)],
          3: [(CHATTER, 2)], 5: [(CHATTER, 2)], 8: [(CHATTER, 2)], 10: [(LDLJ, 4)],
          11: [(CHATTER, 2), (LDLJ, 4)], 12: [(LDLJ, 4), (CHATTER, 3)]}
"""Major evidence (metric, subtask) per episode. Over the last ten (3..12): chatter in
"Grasp the can" in 3, 5, 8, 11 (4; 6 over all twelve), ldlj in "Put the can back down"
in 10, 11, 12 (3), chatter in "Lift the can" in 12 (1); static_fraction only before."""


def pick_can(n: int) -> Assessment:
    """Episode ``n``: its score, 21 - n seconds, its major items each cited by a
    feedback item (except chatter in episode 11), a minor chatter item in episode 12."""
    key = f"pick_can/episode_{n:04d}"
    a = make_assessment(key, score=SCORES[n - 1], duration=21.0 - n)
    evidence, feedback = [], []
    for j, (metric, sub) in enumerate(MAJORS.get(n, [])):
        evidence.append(Evidence(id=f"M{j}", kind="telemetry", metric=metric,
                                 severity="major", t_start=1.0, t_end=2.0, subtask=sub))
        if not (n == 11 and metric == CHATTER):
            feedback.append(FeedbackItem(
                what=f"{metric} too high", where=FeedbackWhere(subtask=sub, t_start=1.0,
                                                               t_end=2.0),
                change=f"fix {metric} in subtask {sub} (episode {n})", evidence=[f"M{j}"],
                severity="major"))
    if n == 12:
        evidence.append(Evidence(id="m1", kind="telemetry", metric=CHATTER, severity="minor",
                                 t_start=3.0, t_end=4.0, subtask=2))
    return a.model_copy(update={"evidence": evidence, "feedback": feedback,
                                "errors": ErrorCounts(major=len(MAJORS.get(n, [])), minor=1)})


def fill(state: Path) -> None:
    with Store.open(state, clock=FixedClock()) as store:
        def add(key: str, operator: str, task: str, a: Assessment) -> None:
            store.upsert_episode(key, ROOT / key, f"fp-{key}", "unitree_json", task=task,
                                 operator=operator, state="complete")
            store.add_assessment(key, a.model_dump(mode="json"), f"fp-{key}")

        add("handover/h01", "ana", "handover", make_assessment("h01", score=5.0))
        for n in range(1, 13):
            add(f"pick_can/episode_{n:04d}", "ana", "pick_can", pick_can(n))
        add("pick_can/experts/x01", "ana", "pick_can", make_assessment("x01", score=0.0))
        add("pick_can/b01", "ben", "pick_can", make_assessment("b01", score=9.0))
        add("pick_can/b02", "ben", "pick_can", make_assessment("b02", score=8.0))


def app_for(tmp_path: Path, operator: str = "ana", **kwargs):
    fill(tmp_path / "state")
    return make_app(tmp_path, operator=operator, root=ROOT, auto_open=False, **kwargs)


async def open_progress(pilot, key: str = "o") -> OperatorScreen:
    await settle(pilot)
    await pilot.press(key)
    await settle(pilot)
    screen = pilot.app.screen
    assert isinstance(screen, OperatorScreen)
    return screen


def shown(screen: OperatorScreen, widget_id: str) -> str:
    return str(screen.query_one(f"#{widget_id}").render())


async def test_key_opens_the_screen_with_hand_computed_numbers(tmp_path: Path) -> None:
    app = app_for(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_progress(pilot)
        view = screen.view
        assert view is not None and (view.operator, view.task) == ("ana", "pick_can")
        assert view.summary is not None and view.summary.n == 12, "no expert episode"
        assert [x.score for x in view.lines] == SCORES
        last = view.latest
        assert last is not None
        assert last.score_avg == (8.0 + 7.0 + 8.5 + 9.0 + 6.0) / 5 == 7.7
        assert last.major_avg == (1 + 0 + 1 + 2 + 2) / 5
        assert last.duration_avg == (13 + 12 + 11 + 10 + 9) / 5
        assert view.summary.success_rate == 100 * 5 / 12
        sem = statistics.stdev(SCORES) / len(SCORES) ** 0.5
        summary = shown(screen, "operator-summary")
        assert "42% (5 of 12)" in summary
        assert f"{statistics.mean(SCORES):.2f} ± {sem:.2f}" in summary  # 6.33 ± 0.52
        assert "last 5 avg  7.70" in summary and "1.20" in summary and "11.0" in summary
        table = shown(screen, "operator-episodes").splitlines()
        assert table[-1].split() == ["12", "…ck_can/episode_0012", "6.0", "7.70", "2", "1.2",
                                     "1", "9.0", "11.0"]
        assert "ana · pick_can" in shown(screen, "operator-title")

        await pilot.press("escape")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen)


async def test_recurring_issues_count_major_items_of_the_last_ten(tmp_path: Path) -> None:
    app = app_for(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_progress(pilot)
        assert screen.view is not None
        issues = [(i.metric, i.subtask_name, i.count, i.window) for i in screen.view.issues]
        assert issues == [(CHATTER, "Grasp the can", 4, 10),
                          (LDLJ, "Put the can back down", 3, 10),
                          (CHATTER, "Lift the can", 1, 10)]
        # episode 11's chatter has no feedback item: the newest advice is episode 8's
        assert [i.change for i in screen.view.issues] == [
            "fix gripper_chatter in subtask 2 (episode 8)",
            "fix ldlj in subtask 4 (episode 12)",
            "fix gripper_chatter in subtask 3 (episode 12)"]
        text = shown(screen, "operator-issues")
        assert "1. gripper_chatter during “Grasp the can” — 4 of the last 10 episodes" in text
        assert "→ fix gripper_chatter in subtask 2 (episode 8)" in text


async def test_next_previous_and_arrows_cycle_operators_and_tasks(tmp_path: Path) -> None:
    app = app_for(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_progress(pilot)

        def at() -> tuple[str, str | None]:
            assert screen.view is not None
            return screen.view.operator, screen.view.task

        assert at() == ("ana", "pick_can") and screen.index == 1, "ana's latest task"
        await pilot.press("right")
        await settle(pilot)
        assert at() == ("ben", "pick_can")
        assert "100% (2 of 2)" in shown(screen, "operator-summary")
        assert "last 2 avg  8.50" in shown(screen, "operator-summary")  # (9 + 8) / 2
        await pilot.press("n")  # past the last view: back to the first
        await settle(pilot)
        assert at() == ("ana", "handover")
        await pilot.press("left")
        await settle(pilot)
        assert at() == ("ben", "pick_can")
        await pilot.press("p")
        await settle(pilot)
        assert at() == ("ana", "pick_can")


async def test_operator_without_episodes_sees_an_empty_state(tmp_path: Path) -> None:
    app = app_for(tmp_path, operator="cara")
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_progress(pilot)
        assert screen.view is not None and screen.view.empty
        text = shown(screen, "operator-empty")
        assert "No assessed episodes of operator cara yet." in text
        assert "Other operators in this store: ana, ben." in text
        assert not screen.query_one("#operator-summary").display
        assert not screen.query_one("#operator-episodes").display
        await pilot.press("right")  # cara sorts last: the next view is the first
        await settle(pilot)
        assert screen.view is not None and (screen.view.operator, screen.view.task) == \
            ("ana", "handover")
        assert screen.query_one("#operator-summary").display


async def test_remapped_key_opens_the_screen(tmp_path: Path) -> None:
    app = app_for(tmp_path, keys=parse_keymap({"operator_progress": "O"}))
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press("o")
        await settle(pilot)
        assert isinstance(app.screen, QueueScreen), "the old key no longer opens it"
        await pilot.press("f1")
        await settle(pilot)
        assert dict((d, keys) for keys, d, _ in app.screen.rows)["Progress"] == "O"
        await pilot.press("escape")
        await open_progress(pilot, "O")


async def test_help_and_palette_offer_the_screen(tmp_path: Path) -> None:
    app = app_for(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await settle(pilot)
        await pilot.press("f1")
        await settle(pilot)
        assert isinstance(app.screen, HelpScreen)
        assert dict((d, keys) for keys, d, _ in app.screen.rows)["Progress"] == "o"
        await pilot.press("escape", "ctrl+p", *"operator progress")
        await settle(pilot)
        await pilot.press("enter")
        await settle(pilot)
        assert isinstance(app.screen, OperatorScreen)
        await pilot.press("f1")
        await settle(pilot)
        rows = {d: keys for keys, d, _ in app.screen.rows}
        assert set(rows["Next operator"].split(" / ")) == {"n", "→"}
        assert set(rows["Prev operator"].split(" / ")) == {"p", "←"}
        assert rows["Back"] == "esc"


async def test_a_new_assessment_updates_the_open_screen(tmp_path: Path) -> None:
    app = app_for(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        screen = await open_progress(pilot)
        key = "pick_can/episode_0013"
        app.engine.store.upsert_episode(key, ROOT / key, f"fp-{key}", "unitree_json",
                                        task="pick_can", operator="ana", state="complete")
        app.engine.assess(key, make_assessment(key, score=10.0))
        await settle(pilot)
        assert screen.view is not None and screen.view.summary is not None
        assert screen.view.summary.n == 13
        assert screen.view.latest is not None
        assert screen.view.latest.score_avg == (7.0 + 8.5 + 9.0 + 6.0 + 10.0) / 5
        assert "last 5 avg  8.10" in shown(screen, "operator-summary")


def test_chart_puts_each_score_at_its_height() -> None:
    cells = score_dots([0.0, 10.0], width=8, rows=4)
    assert cells[3][0] == 0x40, "score 0: bottom-left dot of the first cell"
    assert cells[0][7] == 0x08, "score 10: top-right dot of the last cell"
    assert sum(bits != 0 for row in cells for bits in row) == 2


def test_progress_screen_snapshot(snap_compare, tmp_path: Path) -> None:
    async def run_before(pilot) -> None:
        await open_progress(pilot)

    assert snap_compare(app_for(tmp_path), terminal_size=(100, 30), run_before=run_before)
