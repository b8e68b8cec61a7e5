"""The engine's jobs: the operator's takes have their own worker, the backlog's model
passes wait for the backlog's first passes and for a quiet station (``watch.work_queue``)."""

from __future__ import annotations

import threading

from dqaf_tui.watch.work_queue import Job, WorkQueue


def test_backlog_first_passes_come_before_model_passes_in_order() -> None:
    q = WorkQueue(quiet=lambda: True)
    q.put("a", Job.MODELS)
    q.put("b", Job.BACKLOG)
    q.put("c", Job.BACKLOG)
    q.put("d", Job.MODELS)
    got = [q.get_backlog() for _ in range(4)]
    assert got == [("b", Job.BACKLOG), ("c", Job.BACKLOG), ("a", Job.MODELS),
                   ("d", Job.MODELS)]
    assert q.empty()


def test_model_passes_wait_for_a_quiet_station() -> None:
    busy = threading.Event()
    busy.set()
    q = WorkQueue(quiet=lambda: not busy.is_set(), poll_s=0.01)
    q.put("a", Job.MODELS)
    out: list[object] = []
    t = threading.Thread(target=lambda: out.append(q.get_backlog()))
    t.start()
    t.join(0.3)
    assert t.is_alive() and not out  # a take is being recorded: the model pass waits
    busy.clear()
    q.wake()
    t.join(5.0)
    assert out == [("a", Job.MODELS)]


def test_live_jobs_are_not_taken_by_the_backlog_worker_and_close_wakes_both() -> None:
    q = WorkQueue(quiet=lambda: True)
    q.put("take", Job.LIVE)
    q.put("old", Job.BACKLOG)
    assert q.get_backlog() == ("old", Job.BACKLOG)
    assert q.get_live() == "take"
    out: list[object] = []
    waiting = [threading.Thread(target=lambda: out.append(q.get_live())),
               threading.Thread(target=lambda: out.append(q.get_backlog()))]
    for t in waiting:
        t.start()
    q.close()
    for t in waiting:
        t.join(5.0)
    assert out == [None, None]
