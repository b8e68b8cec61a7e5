"""Assessing several episodes of one task together gives each one's own report."""

from __future__ import annotations

import dataclasses

from synthetic_reaches import backtracked, incomplete, reference, reference_task, stalled, warped

from dqaf_tui.analysis.pipeline import Backends, assess, assess_many
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.robots import generic_profile


def _untimed(report):
    d = report.model_dump(mode="json")
    d["provenance"].pop("timings_ms")
    return d


def _backends(task):
    return Backends(semantic=KinematicProgress([reference()], task))


def test_reports_together_equal_reports_alone():
    task = reference_task()
    backends = _backends(task)
    eps = [warped(1.3, seed=31), stalled(), incomplete(), backtracked()]
    together = assess_many(eps, task, backends)
    alone = [assess(ep, task, backends) for ep in eps]
    assert [_untimed(r) for r in together] == [_untimed(r) for r in alone]
    assert all(r.verdict_basis == "telemetry+semantic" for r in together)
    assert all(r.provenance.timings_ms["semantic"] > 0 for r in together)


def test_an_episode_the_references_cannot_align_is_judged_on_telemetry_alone():
    """Its arms are not the references' (a 5-joint arm against G1 references): no
    traceback, a report that says why it has no semantic trace, and the other
    episodes of the batch keep theirs."""
    task = reference_task()
    backends = _backends(task)
    good = warped(1.1, seed=32)
    arm = generic_profile("arm6", [f"j{i}" for i in range(5)] + ["gripper"])
    odd = dataclasses.replace(good, id="odd", robot=arm, state=good.state[:, :6].copy(),
                              command=good.command[:, :6].copy())
    alone = assess(odd, task, backends)
    assert alone.verdict_basis == "telemetry" and alone.semantic_trace == []
    assert any("5 arm joints, the references have 14" in n for n in alone.provenance.notes)
    got = assess_many([good, odd], task, backends)
    assert [_untimed(r) for r in got] == [_untimed(assess(good, task, backends)),
                                          _untimed(alone)]
    assert got[0].verdict_basis == "telemetry+semantic"
