"""The start-up backlog's bookkeeping (``dqaf_tui.watch.backlog``), event by event."""

from __future__ import annotations

from dqaf_tui.episode import EpisodeState as S
from dqaf_tui.events import Assessed, Discovered, EngineError, StateChanged
from dqaf_tui.watch.backlog import Backlog


def found(b: Backlog, key: str, state: S = S.DISCOVERED) -> None:
    b.apply(Discovered(key, path=f"/r/{key}", state=state))


def test_the_summary_comes_once_when_every_episode_of_the_scan_is_settled() -> None:
    b = Backlog()
    for key in ("a", "b", "c"):
        found(b, key)
    found(b, "old", S.ASSESSED)  # assessed in an earlier run: nothing to wait for
    assert b.summary() is None, "still scanning"
    b.scanned()
    b.apply(StateChanged("a", state=S.COMPLETE))
    b.apply(Assessed("a", assessment_id=1))
    b.apply(Assessed("b", assessment_id=2))
    assert b.summary() is None, "c is still to assess"
    b.apply(StateChanged("c", state=S.FAILED, reason="holds no complete frame"))
    b.apply(EngineError("c", message="holds no complete frame"))
    assert b.summary() == "4 episodes found, 1 could not be assessed"
    assert b.summary() is None, "told once"


def test_none_of_the_backlog_opens_or_announces_itself() -> None:
    b = Backlog()
    found(b, "a")
    assert not b.opens_by_itself("a") and not b.opens_by_itself("new"), "while scanning"
    b.scanned()
    found(b, "new")  # after the scan: a take of this session
    assert not b.opens_by_itself("a") and b.opens_by_itself("new")
    assert not b.announces_itself("a") and b.announces_itself("new")
    assert b.announces_itself(None), "an engine-wide notice is never the backlog's"


def test_an_episode_found_recording_is_a_take_of_this_session() -> None:
    b = Backlog()
    found(b, "a")
    found(b, "live")
    b.scanned()
    b.apply(StateChanged("live", state=S.RECORDING))
    assert b.opens_by_itself("live") and b.announces_itself("live")
    b.apply(Assessed("a", assessment_id=1))
    assert b.summary() == "1 episode found and assessed", "the live take is not waited for"


def test_an_empty_scan_says_nothing() -> None:
    b = Backlog()
    b.scanned()
    assert b.settled and b.summary() is None


def test_a_backlog_assessed_provisionally_says_the_models_follow() -> None:
    b = Backlog()
    for key in ("a", "b"):
        found(b, key)
    b.scanned()
    b.apply(Assessed("a", assessment_id=1, provisional=True))
    b.apply(Assessed("b", assessment_id=2, provisional=True))
    b.apply(Assessed("a", assessment_id=3, provisional=False))  # a's model pass came
    assert b.summary() == "2 episodes found and assessed; the models' assessments follow"


def test_a_backlog_whose_model_passes_all_came_says_nothing_of_them() -> None:
    b = Backlog()
    found(b, "a")
    b.apply(Assessed("a", assessment_id=1, provisional=True))
    b.apply(Assessed("a", assessment_id=2, provisional=False))
    b.scanned()
    assert b.summary() == "1 episode found and assessed"
