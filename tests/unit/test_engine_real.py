"""The telemetry engine on real G1 data: calibrated on experts, clean vs damaged episodes.

Episodes 0-5 of the real G1 Inspire pick dataset serve as the experts (thresholds
calibrated with ``calibration.calibrate`` on ``telemetry.measure``); episodes 6-11 are
assessed clean, then with one realistic defect injected (``defects_real``): each
defect must come out as a **major** error of its metric, in segments that overlap the
injected window, and lower the score. Run with ``-s`` to see the numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import orjson
import pytest
from defects_real import INJECTORS, Injected

from dqaf_tui.analysis.calibration import calibrate
from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.analysis.telemetry import measure
from dqaf_tui.episode import Episode
from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.sources.lerobot import read_lerobot_dataset
from dqaf_tui.task import Task

pytestmark = pytest.mark.realdata

EXPERTS = range(0, 6)
HELD_OUT = range(6, 12)
#: Where each defect starts, as a fraction of the episode's duration, per held-out
#: episode: the defects fall at different places relative to the 2.5 s segment grid.
START_FRACTION = {6: 0.3, 7: 0.4, 8: 0.5, 9: 0.35, 10: 0.45, 11: 0.55}


@dataclass
class RealSet:
    episodes: list[Episode]
    task: Task


@pytest.fixture(scope="module")
def real(real_data_dir: Path) -> RealSet:
    episodes = list(read_lerobot_dataset(real_data_dir, robot_hint="g1_inspire"))
    assert len(episodes) == 12
    experts = [episodes[i] for i in EXPERTS]
    th = calibrate([measure(e) for e in experts], [e.id for e in experts])
    return RealSet(episodes, Task(name="pick_bottle", robot="g1_inspire", thresholds=th))


@pytest.fixture(scope="module")
def clean(real: RealSet) -> dict[int, Assessment]:
    return {i: assess(real.episodes[i], real.task) for i in HELD_OUT}


def inject(real: RealSet, kind: str, index: int) -> Injected:
    ep = real.episodes[index]
    return INJECTORS[kind](ep, START_FRACTION[index] * ep.duration)


def exceeding_windows(a: Assessment, e: Evidence) -> list[tuple[float, float]]:
    """Time spans of the evidence's segments whose status is ``exceed``."""
    return [(a.segments[j].t_start, a.segments[j].t_end) for j in e.segments
            if a.segments[j].status[e.metric] == "exceed"]


def detection(a: Assessment, inj: Injected) -> Evidence | None:
    """The major telemetry evidence of the defect's metric overlapping its window."""
    for e in a.evidence:
        if e.kind != "telemetry" or e.metric != inj.metric or e.severity != "major" \
                or e.status != "exceed":
            continue
        if any(s < inj.t_end and inj.t_start < t for s, t in exceeding_windows(a, e)):
            return e
    return None


def test_calibration_from_real_experts(real: RealSet) -> None:
    th = real.task.thresholds
    assert th is not None and th.n_experts == 6 and len(th.experts) == 6
    for key, level in (("episode", th.episode), ("segment", th.segment)):
        assert set(level) == set(METRICS)
        for name, lv in level.items():
            assert lv.threshold >= METRICS[name].threshold_floor[key]
            assert lv.spread >= METRICS[name].spread_floor[key]
    # the experts never come near a joint limit: the floor keeps the threshold nonzero
    floor = METRICS["action_saturation"].threshold_floor["segment"]
    assert th.segment["action_saturation"].threshold == floor
    # a clean real 2.5 s segment: LDLJ 11-15.3; the threshold lies inside that range
    assert 13.0 < th.segment["ldlj"].threshold < 16.0


def test_clean_real_episodes_have_no_major_errors(clean: dict[int, Assessment]) -> None:
    print("\nclean held-out episodes (calibrated on episodes 0-5)")
    print(f"{'episode':<16}{'major':>6}{'minor':>6}{'score':>7}  verdict  major evidence")
    for a in clean.values():
        majors = [f"{e.metric}@{e.t_start:.1f}-{e.t_end:.1f}" for e in a.evidence
                  if e.severity == "major" and e.status == "exceed"]
        print(f"{a.episode.id:<16}{a.errors.major:>6}{a.errors.minor:>6}"
              f"{a.quality.score:>7.2f}  {a.verdict:<8} {' '.join(majors)}")
    without_major = sum(1 for a in clean.values() if a.errors.major == 0)
    assert without_major >= 5, f"only {without_major} of 6 clean episodes without major error"
    assert all(a.verdict == "pass" for a in clean.values())
    assert all(a.thresholds.source == "calibrated" for a in clean.values())


def test_clean_real_reports_are_valid_json(clean: dict[int, Assessment]) -> None:
    for a in clean.values():
        doc = orjson.loads(orjson.dumps(a.model_dump(mode="json")))
        assert set(doc["metrics"]) == set(METRICS)
        assert all(v is not None for v in doc["metrics"].values())
        assert doc["segments"][-1]["t_end"] == pytest.approx(a.episode.duration_s, abs=0.05)


@pytest.mark.parametrize("index", HELD_OUT)
@pytest.mark.parametrize("kind", sorted(INJECTORS))
def test_injected_defect_is_a_major_error_in_its_window(
        real: RealSet, clean: dict[int, Assessment], kind: str, index: int) -> None:
    inj = inject(real, kind, index)
    a = assess(inj.episode, real.task)
    found = detection(a, inj)
    assert found is not None, (
        f"{kind} ({inj.detail}) at {inj.t_start:.1f}-{inj.t_end:.1f} s not found as a major "
        f"{inj.metric} error; evidence: "
        + "; ".join(f"{e.metric} {e.severity} {e.t_start}-{e.t_end}" for e in a.evidence))
    before = clean[index]
    assert a.errors.major >= max(1, before.errors.major)
    assert a.quality.subscores[inj.metric] < 0.5
    if before.quality.subscores[inj.metric] > 0.0:  # else already at the bottom
        assert a.quality.subscores[inj.metric] < before.quality.subscores[inj.metric]
        assert a.quality.score < before.quality.score


def test_defect_detection_table(real: RealSet, clean: dict[int, Assessment]) -> None:
    """The detection table over every defect and held-out episode (printed)."""
    print(f"\n{'defect':<11}{'episode':<16}{'window s':>12}  {'found':<6}"
          f"{'value':>9}{'theta':>8}{'score clean->damaged':>22}")
    found = 0
    for kind in sorted(INJECTORS):
        for i in HELD_OUT:
            inj = inject(real, kind, i)
            a = assess(inj.episode, real.task)
            hit = detection(a, inj)
            found += hit is not None
            print(f"{kind:<11}{real.episodes[i].id:<16}"
                  f"{inj.t_start:>5.1f}-{inj.t_end:<6.1f}  {'yes' if hit else 'NO':<6}"
                  f"{hit.value if hit else float('nan'):>9.3f}"
                  f"{hit.threshold if hit else float('nan'):>8.3f}"
                  f"{clean[i].quality.score:>12.2f} -> {a.quality.score:<6.2f}")
    assert found == len(INJECTORS) * len(HELD_OUT)


def test_defect_windows_are_localized(real: RealSet) -> None:
    """The worst segment of the defect's metric lies in the injected window, so the
    evidence points at the defect and not at some other moment of the episode."""
    for kind in sorted(INJECTORS):
        for i in HELD_OUT:
            inj = inject(real, kind, i)
            a = assess(inj.episode, real.task)
            values = [s.metrics[inj.metric] for s in a.segments]
            worst = max(v for v in values if v is not None)
            spans = [(s.t_start, s.t_end) for s, v in zip(a.segments, values, strict=True)
                     if v is not None and v >= worst - 1e-9]
            assert any(s < inj.t_end and inj.t_start < t for s, t in spans), (kind, i, spans)
