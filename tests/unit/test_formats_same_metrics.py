"""One episode, three formats, one assessment: an xr_teleoperate folder (the recorder's
bytes), a LeRobot v2.1 dataset and an MCAP file (ROS 2 ``JointState`` in CDR) of the
same arrays give the same metrics, segments, evidence and score through
``dqaf-tui analyze --json``.

The xr_teleoperate JSON and the MCAP file keep float64 values, so those two agree to
float precision (the report's 1e-6 rounding). LeRobot stores float32 values and
timestamps: its LDLJ and chatter rate agree to 1e-4 (relative), the fractions to one
step of a segment. A real episode, written back in the three formats, also gives the
assessment of the original dataset episode.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fixtures_writers import G1_INSPIRE, FixtureEpisode, write_lerobot, write_mcap, write_xr_episode

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.cli import main
from dqaf_tui.simulate import EpisodeSpec, parse_defect, simulate_episode
from dqaf_tui.sources.lerobot import read_lerobot_episode
from dqaf_tui.task import load_task

TASK = 'name = "pick"\nrobot = "g1_inspire"\n'
FRACTIONS = ("action_saturation", "static_fraction")


def simulated() -> FixtureEpisode:
    """A simulated operator episode with chatter and a tremor (so there is evidence)."""
    spec = EpisodeSpec(seed=3, images=False,
                       defects=(parse_defect("chatter"), parse_defect("jerk")))
    sim = simulate_episode(spec)
    return FixtureEpisode(sim.state, sim.command, sim.spec.fps, "Pick up the can.")


def write_all(root: Path, ep: FixtureEpisode) -> dict[str, Path]:
    (root / "task.toml").write_text(TASK)
    return {"unitree_json": write_xr_episode(root / "xr" / "episode_0001", ep),
            "lerobot": write_lerobot(root / "lerobot", [ep]),
            "mcap": write_mcap(root / "episode.mcap", ep, G1_INSPIRE.joint_names)}


def analyze(capsys: pytest.CaptureFixture[str], root: Path, paths: dict[str, Path]
            ) -> dict[str, dict]:
    code = main(["analyze", *map(str, paths.values()), "--task", str(root / "task.toml"),
                 "--json", "--no-vlm"])
    out, err = capsys.readouterr()
    assert code == 0, err
    reports = [json.loads(x) for x in out.splitlines()]
    assert [r["episode"]["format"] for r in reports] == list(paths)
    return dict(zip(paths, reports, strict=True))


def close(a: float | None, b: float | None, metric: str, float32: bool) -> bool:
    if a is None or b is None:
        return a is b
    if not float32:
        return abs(a - b) <= 2e-6                       # the report rounds to 1e-6
    if metric in FRACTIONS:
        return abs(a - b) <= 1.0 / 75.0 + 1e-9          # one step of a 2.5 s segment
    return a == pytest.approx(b, rel=1e-4)


def same_assessment(ref: dict, other: dict, float32: bool) -> None:
    ea, eb = ref["episode"], other["episode"]
    assert (eb["frames"], eb["fps"]) == (ea["frames"], ea["fps"])
    assert eb["duration_s"] == pytest.approx(ea["duration_s"], abs=1e-3)
    for m in METRICS:
        assert close(ref["metrics"][m], other["metrics"][m], m, float32), \
            (m, ref["metrics"][m], other["metrics"][m])
    assert len(ref["segments"]) == len(other["segments"])
    for sa, sb in zip(ref["segments"], other["segments"], strict=True):
        assert (sb["t_start"], sb["t_end"]) == pytest.approx((sa["t_start"], sa["t_end"]),
                                                            abs=1e-3)
        for m in METRICS:
            assert close(sa["metrics"][m], sb["metrics"][m], m, float32), \
                (sa["index"], m, sa["metrics"][m], sb["metrics"][m])
        assert sb["status"] == sa["status"]
    key = [(e["metric"], e["severity"], e["status"], e["t_start"], e["t_end"])
           for e in ref["evidence"]]
    assert [(e["metric"], e["severity"], e["status"], e["t_start"], e["t_end"])
            for e in other["evidence"]] == key
    assert other["errors"] == ref["errors"] and other["verdict"] == ref["verdict"]
    assert other["quality"]["score"] == pytest.approx(ref["quality"]["score"], abs=1e-3)


def test_simulated_episode_same_in_three_formats(tmp_path: Path, capsys) -> None:
    ep = simulated()
    reports = analyze(capsys, tmp_path, write_all(tmp_path, ep))
    xr = reports["unitree_json"]
    assert xr["evidence"], "the damaged episode must give evidence to compare"
    assert any(e["metric"] == "gripper_chatter" for e in xr["evidence"])
    same_assessment(xr, reports["mcap"], float32=False)
    same_assessment(xr, reports["lerobot"], float32=True)


def test_the_comparison_sees_a_difference(tmp_path: Path, capsys) -> None:
    """A one-sample difference in the right-arm command changes the compared numbers."""
    ep = simulated()
    other = FixtureEpisode(ep.state, ep.command.copy(), ep.fps, ep.task)
    other.command[200, 10] += 0.05
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a = analyze(capsys, tmp_path / "a", {"mcap": write_all(tmp_path / "a", ep)["mcap"]})
    b = analyze(capsys, tmp_path / "b", {"mcap": write_all(tmp_path / "b", other)["mcap"]})
    with pytest.raises(AssertionError):
        same_assessment(a["mcap"], b["mcap"], float32=True)


@pytest.mark.realdata
def test_real_episode_same_in_three_formats(real_data_dir: Path, tmp_path: Path,
                                            capsys) -> None:
    real = read_lerobot_episode(real_data_dir, 7, robot_hint="g1_inspire")
    ep = FixtureEpisode(np.asarray(real.state), np.asarray(real.command), real.fps,
                        real.task_text or "Pick up the yellow bottle on the table.")
    reports = analyze(capsys, tmp_path, write_all(tmp_path, ep))
    xr = reports["unitree_json"]
    same_assessment(xr, reports["mcap"], float32=False)
    same_assessment(xr, reports["lerobot"], float32=True)   # float32 timestamps
    original = assess(real, load_task(tmp_path / "task.toml")).model_dump(mode="json")
    same_assessment(original, reports["lerobot"], float32=False)
