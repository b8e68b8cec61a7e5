"""Bad input to the assessment engine: a clear warning or error, never a crash or NaN.

Episodes with NaN/inf samples, absurd values, fewer samples than one segment (down to
none), a robot that never moves, an unusable frame rate, and recordings whose
dimensions disagree with the robot profile. Each is assessed with and without a
kinematic progress backend; the report must serialize to strict JSON (no NaN or
Infinity token, every number finite) and say in words what was wrong.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
import orjson
import pytest
from fixtures_writers import G1_INSPIRE, synthetic_episode, write_lerobot

from dqaf_tui.analysis.pipeline import Backends, assess
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.cli import main
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.report import Assessment
from dqaf_tui.robots import ARMS
from dqaf_tui.simulate import EpisodeSpec, simulate_episode
from dqaf_tui.simulate.motion import PLAN
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.simulate.taskfile import reference_frames
from dqaf_tui.sources.detect import discover
from dqaf_tui.task import Reference, ReferenceFrame, Task

ARM_COLS = G1_INSPIRE.columns(ARMS)


def _episode(seed: int, skill: str = "operator") -> tuple[Episode, list[ReferenceFrame]]:
    sim = simulate_episode(EpisodeSpec(seed=seed, images=False, skill=skill))  # type: ignore[arg-type]
    ep = Episode(f"sim{seed}", Path(f"sim{seed}"), SourceFormat.UNITREE_JSON, sim.robot,
                 sim.spec.fps, sim.t, sim.state, sim.command)
    frames = [ReferenceFrame(t=f.t, subtask=f.subtask, caption=f.caption)
              for f in reference_frames(sim)]
    return ep, frames


@pytest.fixture(scope="module")
def setup() -> tuple[Episode, Task, KinematicProgress]:
    ref, frames = _episode(11, "expert")
    task = Task(name="pick_can", robot="g1_inspire", plan=list(PLAN),
                reference=Reference(frames=frames))
    return _episode(12)[0], task, KinematicProgress([ref], task)


def finite_everywhere(obj: object, where: str = "report") -> None:
    """Every number in the dumped report is finite."""
    if isinstance(obj, float):
        assert math.isfinite(obj), f"{where} = {obj}"
    elif isinstance(obj, dict):
        for k, v in obj.items():
            finite_everywhere(v, f"{where}.{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            finite_everywhere(v, f"{where}[{i}]")


def strict_json(a: Assessment) -> dict:
    doc = a.model_dump(mode="json")
    finite_everywhere(doc)
    text = orjson.dumps(doc).decode()

    def no_constant(token: str) -> None:
        raise AssertionError(f"{token} in the JSON")

    return json.loads(text, parse_constant=no_constant)


def modified(ep: Episode, change: Callable[[np.ndarray, np.ndarray], None]) -> Episode:
    cmd, state = ep.command.copy(), ep.state.copy()
    change(cmd, state)
    return replace(ep, command=cmd, state=state)


def both_ways(ep: Episode, task: Task, kin: KinematicProgress) -> list[Assessment]:
    """The assessment telemetry-only and with kinematic progress; both strict JSON."""
    out = [assess(ep, task), assess(ep, task, Backends(semantic=kin))]
    for a in out:
        doc = strict_json(a)
        assert 0.0 <= doc["quality"]["score"] <= 10.0
        assert 0.0 <= doc["quality"]["telemetry_score"] <= 10.0
        assert doc["verdict"] in ("pass", "fail")
    return out


def warned(a: Assessment, *words: str) -> bool:
    text = " | ".join(a.episode.warnings).lower()
    return all(w.lower() in text for w in words)


def test_clean_simulated_episode_has_no_warning_about_samples(setup) -> None:
    ep, task, kin = setup
    plain, traced = both_ways(ep, task, kin)
    assert not plain.semantic_trace and traced.semantic_trace
    for a in (plain, traced):
        assert not warned(a, "interpolated") and not warned(a, "physical")
        assert all(v is not None for v in a.metrics.values())


def test_nan_and_inf_samples_are_interpolated_and_named(setup) -> None:
    ep, task, kin = setup

    def damage(cmd: np.ndarray, state: np.ndarray) -> None:
        cmd[40:55, 10] = np.nan            # right elbow command
        cmd[80, 8] = np.inf
        cmd[81, 8] = -np.inf
        state[100:130, :] = np.nan         # the whole measured state for 1 s
        cmd[150:160, 20:26] = np.nan       # right hand command

    clean = assess(ep, task)
    for a in both_ways(modified(ep, damage), task, kin):
        assert warned(a, "nan/inf command samples interpolated", "kRightElbow")
        assert warned(a, "closure samples interpolated", "right_hand")
        assert all(v is not None for v in a.metrics.values())
        assert a.metrics["ldlj"] == pytest.approx(clean.metrics["ldlj"], abs=1.0)


def test_absurd_values_are_treated_as_missing(setup) -> None:
    ep, task, kin = setup

    def spikes(cmd: np.ndarray, state: np.ndarray) -> None:
        cmd[100:103, 9] = 1e9
        state[100:103, 9] = -1e9
        cmd[200, 22] = 1e300               # right hand joint

    clean = assess(ep, task)
    for a in both_ways(modified(ep, spikes), task, kin):
        assert warned(a, "beyond any physical joint range", "kRightShoulderYaw")
        assert warned(a, "kRightHandMiddle")
        # the spikes neither saturate nor stall nor jerk the episode
        assert a.metrics == pytest.approx(clean.metrics, abs=0.05)
        assert a.errors.major == clean.errors.major


def test_absurd_values_everywhere_cannot_pass(setup) -> None:
    ep, task, kin = setup

    def all_absurd(cmd: np.ndarray, state: np.ndarray) -> None:
        cmd[:] = 1e9
        state[:] = 1e9

    for a in both_ways(modified(ep, all_absurd), task, kin):
        assert all(v is None for v in a.metrics.values())
        assert warned(a, "no telemetry metric could be computed")
        assert a.verdict == "fail" and a.quality.telemetry_score == 0.0


def test_all_nan_episode_is_unmeasurable(setup) -> None:
    ep, task, kin = setup

    def wipe(cmd: np.ndarray, state: np.ndarray) -> None:
        cmd[:] = np.nan
        state[:] = np.nan

    for a in both_ways(modified(ep, wipe), task, kin):
        assert warned(a, "no finite command sample", "kRightElbow")
        assert a.verdict == "fail" and a.quality.score == 0.0


@pytest.mark.parametrize("n", [0, 1, 2, 4, 5, 20, 74])
def test_episode_shorter_than_one_segment(setup, n: int) -> None:
    ep, task, kin = setup
    short = replace(ep, t=ep.t[:n], state=ep.state[:n], command=ep.command[:n])
    for a in both_ways(short, task, kin):
        assert len(a.segments) == (1 if n else 0)
        if n:
            assert warned(a, "less than one 2.5 s segment")
        if n < 2:
            assert a.verdict == "fail" and warned(a, "no telemetry metric could be computed")
        if n < 31:  # the static fraction's 1 s speed window
            assert a.metrics["static_fraction"] is None and warned(a, "static fraction undefined")


@pytest.mark.parametrize("n", [1, 5, 29])
def test_a_take_too_short_to_judge_says_so_and_asks_for_a_redo(setup, n: int) -> None:
    ep, task, kin = setup
    short = replace(ep, t=ep.t[:n], state=ep.state[:n], command=ep.command[:n])
    for a in both_ways(short, task, kin):
        (bad,) = [e for e in a.evidence if e.metric == "unusable_recording"]
        assert (bad.status, bad.severity, bad.kind) == ("exceed", "major", "telemetry")
        assert f"{n} frame" in bad.detail and "too short to judge" in bad.detail
        assert a.verdict == "fail" and a.errors.major >= 1
        assert a.verdict_basis == "unmeasurable" and a.quality.score == 0.0
        first = a.feedback[0]
        assert "cannot be judged" in first.what and first.change.startswith("Redo")
        assert first.evidence == [bad.id] and first.severity == "major"
        assert not any("No problems found" in f.what for f in a.feedback)


def test_robot_that_never_moves_is_caught(setup) -> None:
    ep, task, kin = setup
    n = 300
    still = replace(ep, t=np.arange(n) / ep.fps, state=np.tile(ep.state[0], (n, 1)),
                    command=np.tile(ep.command[0], (n, 1)))
    for a in both_ways(still, task, kin):
        assert a.metrics["static_fraction"] == 1.0
        assert a.metrics["ldlj"] is None and a.metrics["action_saturation"] is None
        assert warned(a, "never move") and warned(a, "constant over the episode")
        majors = [e for e in a.evidence if e.severity == "major" and e.status == "exceed"]
        assert any(e.metric == "static_fraction" for e in majors)
        assert a.quality.subscores["static_fraction"] == 0.0
    with_trace = both_ways(still, task, kin)[1]
    assert with_trace.verdict == "fail"  # the plan was never completed


@pytest.mark.parametrize("fps", [0.0, -30.0, float("nan"), float("inf"), 1e5, 1e9, 1e-300,
                                 0.5, 2000.0])
def test_unusable_frame_rate(setup, fps: float) -> None:
    ep, task, kin = setup
    for a in both_ways(replace(ep, fps=fps), task, kin):
        assert warned(a, "unusable", "Hz from the timestamps")
        assert a.episode.fps == pytest.approx(30.0)
        assert a.episode.duration_s == pytest.approx(ep.duration, abs=1e-3)


def test_episode_with_wrong_dimensions_is_refused() -> None:
    ep = synthetic_episode(n=30, dim=20)
    with pytest.raises(ValueError, match="expected"):
        Episode("e", Path("e"), SourceFormat.LEROBOT, G1_INSPIRE, 30.0, ep.t, ep.state,
                ep.command)


def test_lerobot_dimensions_disagreeing_with_the_task_robot(tmp_path: Path, capsys) -> None:
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=90, dim=20)],
                         names=list(G1_INSPIRE.joint_names[:20]))
    with pytest.raises(EpisodeReadError, match="26 joints"):
        discover(root, robot_hint="g1_inspire")[0].load()
    task = tmp_path / "task.toml"
    task.write_text('name = "t"\nrobot = "g1_inspire"\n')
    code = main(["analyze", str(root), "--task", str(task), "--json", "--no-vlm"])
    out, err = capsys.readouterr()
    assert code == 1
    line = json.loads(out.strip())
    assert "26 joints" in line["error"] and line["episode"]["id"] == "episode_000000"
    assert "Traceback" not in err


def test_xr_arm_with_missing_joints_is_excluded_with_warning(tmp_path: Path, setup) -> None:
    """A right arm recorded with 5 of its 7 joints: that arm is left out, the rest is
    assessed, the report says why."""
    ep, task, kin = setup
    w = RecorderWriter(tmp_path / "episode_5", fps=30.0)
    w.create()
    sl = G1_INSPIRE.slices()
    keys = {"left_arm": "left_arm", "right_arm": "right_arm", "left_hand": "left_ee",
            "right_hand": "right_ee"}
    for i in range(150):
        row = {keys[p.value]: ep.command[i, s].tolist() for p, s in sl.items()}
        row["right_arm"] = row["right_arm"][:5]
        w.add(row, row)
    w.finish()
    loaded = discover(tmp_path / "episode_5", robot_hint="g1_inspire")[0].load()
    for a in both_ways(loaded, task, kin):
        assert warned(a, "right_arm")
        assert warned(a, "no finite command sample", "kRightElbow")
        assert a.metrics["static_fraction"] is not None

