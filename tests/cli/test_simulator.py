"""The episode simulator: read-back fidelity, determinism, defect windows, pacing, labels."""

from __future__ import annotations

import hashlib
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from dqaf_tui.episode import EpisodeState
from dqaf_tui.robots import ARMS, BodyPart, HandType
from dqaf_tui.simulate import (
    Defect,
    DefectKind,
    EpisodeSpec,
    SimulatedEpisode,
    SpecError,
    main,
    parse_defect,
    read_labels,
    simulate,
    simulate_episode,
    write_episode,
)
from dqaf_tui.simulate.defects import SATURATED_JOINTS
from dqaf_tui.sources.unitree_json import read_unitree_episode
from dqaf_tui.task import load_task

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "sample_episodes" / "pick_can"


def _closure(sim: SimulatedEpisode, kind: str = "command") -> np.ndarray:
    arr = sim.command if kind == "command" else sim.state
    sl = sim.robot.slices()[BodyPart.RIGHT_HAND]
    return sim.robot.hand_models[BodyPart.RIGHT_HAND].closure(arr[:, sl])


def _transitions(c: np.ndarray, close: float = 0.40, open_: float = 0.25) -> np.ndarray:
    """Indices where a hysteresis-binarized closure changes state."""
    state = c[0] > close
    out = []
    for i, v in enumerate(c):
        if (not state and v > close) or (state and v < open_):
            state = not state
            out.append(i)
    return np.asarray(out, dtype=int)


def _arm_speed(sim: SimulatedEpisode) -> np.ndarray:
    arms = sim.command[:, sim.robot.columns(ARMS)]
    return np.r_[0.0, np.linalg.norm(np.diff(arms, axis=0), axis=1) * sim.spec.fps]


def _md5(p: Path) -> str:
    return hashlib.md5(p.read_bytes()).hexdigest()

# --- the written folder reads back -----------------------------------------------------

def test_written_episode_reads_back_identically(tmp_path: Path) -> None:
    spec = EpisodeSpec(seed=4, duration=1.5, cameras=("color_0", "color_2"))
    sim = write_episode(spec, tmp_path / "episode_0001")
    ep = read_unitree_episode(tmp_path / "episode_0001", robot="g1_inspire")
    assert ep.status is EpisodeState.COMPLETE
    assert ep.n_frames == sim.n_frames == round(1.5 * 30)
    assert ep.fps == 30.0
    np.testing.assert_array_equal(ep.t, sim.t)
    np.testing.assert_allclose(ep.command, sim.command, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ep.state, sim.state, rtol=0, atol=1e-12)
    assert ep.robot.name == "g1_inspire" and ep.robot.dim == 26
    assert sorted(ep.frames) == ["color_0", "color_2"]
    for cam in ep.frames.values():
        assert len(cam.times()) == ep.n_frames
        img = cam.read(ep.n_frames - 1, max_side=None)
        assert img is not None and img.shape == (480, 640, 3)
    assert not [w for w in ep.warnings if "missing" in w or "dropped" in w]
    assert ep.task_text == "Pick up the can on the table."


@pytest.mark.parametrize(("style", "keys", "hand"), [
    ("at_once", "ee", HandType.INSPIRE), ("incremental", "avp", HandType.DEX3),
    ("incremental", "ee", HandType.DEX1), ("at_once", "avp", HandType.NONE),
])
def test_recorder_variants_read_back(tmp_path: Path, style: str, keys: str,
                                     hand: HandType) -> None:
    spec = EpisodeSpec(seed=1, duration=1.0, style=style, keys=keys, hand=hand,  # type: ignore[arg-type]
                       images=False)
    sim = write_episode(spec, tmp_path / "ep")
    ep = read_unitree_episode(tmp_path / "ep", robot=sim.robot.name)
    assert ep.status is EpisodeState.COMPLETE and ep.n_frames == sim.n_frames
    np.testing.assert_array_equal(ep.command, sim.command)
    np.testing.assert_array_equal(ep.state, sim.state)


def test_sparse_images(tmp_path: Path) -> None:
    write_episode(EpisodeSpec(seed=1, duration=1.0, image_every=3), tmp_path / "ep")
    cam = read_unitree_episode(tmp_path / "ep").frames["color_0"]
    np.testing.assert_allclose(cam.times(), np.arange(10) * 0.1)


def test_values_lie_inside_the_robot_limits() -> None:
    sim = simulate_episode(EpisodeSpec(seed=8, defects=(Defect(DefectKind.JERK),)))
    lower, upper = sim.robot.limits()
    for arr in (sim.command, sim.state):
        assert np.all(arr >= lower - 1e-9) and np.all(arr <= upper + 1e-9)
    # the clean motion stays well inside the arm limits (no saturation by accident)
    clean = simulate_episode(EpisodeSpec(seed=8))
    arms = clean.robot.columns(ARMS)
    margin = 0.1 * (upper[arms] - lower[arms])
    assert np.all(clean.command[:, arms] > lower[arms] + margin)
    assert np.all(clean.command[:, arms] < upper[arms] - margin)


def test_grasp_closes_the_hand_partly_and_releases() -> None:
    sim = simulate_episode(EpisodeSpec(seed=2))
    c = _closure(sim)
    assert 0.45 < c.max() < 0.7  # a big can: closure well below 100 %
    assert c[0] < 0.2 and c[-1] < 0.2
    held = sim.scene.grasped
    assert held.any() and not held[0] and not held[-1]
    # the fingers stop on the can: the measured closure stays below the commanded one
    assert _closure(sim, "state")[held].max() < c.max() - 0.03


# --- determinism -------------------------------------------------------------------------

def test_same_seed_same_bytes(tmp_path: Path) -> None:
    spec = EpisodeSpec(seed=21, duration=1.0, defects=(Defect(DefectKind.CHATTER, 0.2, 0.8),))
    write_episode(spec, tmp_path / "a")
    write_episode(spec, tmp_path / "b")
    write_episode(EpisodeSpec(seed=22, duration=1.0), tmp_path / "c")
    assert _md5(tmp_path / "a" / "data.json") == _md5(tmp_path / "b" / "data.json")
    assert _md5(tmp_path / "a" / "data.json") != _md5(tmp_path / "c" / "data.json")
    jpg = "colors/000010_color_0.jpg"
    assert _md5(tmp_path / "a" / jpg) == _md5(tmp_path / "b" / jpg)


# --- defects sit where they were asked ------------------------------------------------

def test_chatter_toggles_inside_the_window_only() -> None:
    sim = simulate_episode(EpisodeSpec(seed=5, defects=(parse_defect("chatter:1.5-3"),)))
    t = sim.t[_transitions(_closure(sim))]
    inside = t[(t >= 1.5) & (t <= 3.2)]
    assert len(inside) >= 5  # several toggles per second
    assert len(t) - len(inside) <= 2  # elsewhere only the grasp and the release


def test_saturation_pins_the_command_at_the_limit() -> None:
    sim = simulate_episode(EpisodeSpec(seed=6, defects=(parse_defect("saturation:6-7.5"),)))
    lower, upper = sim.robot.limits()
    cols = sim.robot.columns((BodyPart.RIGHT_ARM,))[list(SATURATED_JOINTS)]
    win = (sim.t >= 6.0) & (sim.t <= 7.5)
    for c in cols:
        at_limit = np.isclose(sim.command[:, c], lower[c], atol=1e-9) | \
            np.isclose(sim.command[:, c], upper[c], atol=1e-9)
        assert at_limit[win].all()
        assert not at_limit[sim.t < 4.0].any() and not at_limit[sim.t > 9.5].any()


def test_stall_holds_still_and_lengthens_the_episode() -> None:
    clean = simulate_episode(EpisodeSpec(seed=7))
    sim = simulate_episode(EpisodeSpec(seed=7, defects=(parse_defect("stall:2-4.5"),)))
    assert abs((sim.n_frames - clean.n_frames) - 2.5 * 30) <= 1
    win = (sim.t > 2.2) & (sim.t < 4.3)
    moving = np.median(_arm_speed(clean)[(clean.t > 2.2) & (clean.t < 4.3)])
    assert np.median(_arm_speed(sim)[win]) < 0.25 * moving
    assert np.median(_arm_speed(sim)[win]) < 0.2  # rad/s: only the operator's drift
    assert sim.causes[0].kind is DefectKind.STALL and sim.causes[0].t_start == 2.0


def test_jerk_adds_tremor_in_the_window() -> None:
    sim = simulate_episode(EpisodeSpec(seed=9, defects=(parse_defect("jerk:5-7"),)))
    arm = sim.command[:, sim.robot.columns((BodyPart.RIGHT_ARM,))]
    k = np.ones(7) / 7
    resid = np.stack([a - np.convolve(a, k, "same") for a in arm.T], 1)[5:-5]
    t = sim.t[5:-5]
    inside = resid[(t > 5.3) & (t < 6.7)].std(axis=0).max()
    outside = resid[(t < 4.5) | (t > 7.5)].std(axis=0).max()
    assert inside > 5 * outside and inside > 0.01


def test_backtrack_goes_back_a_plan_step_and_redoes_it() -> None:
    sim = simulate_episode(EpisodeSpec(seed=3, defects=(Defect(DefectKind.BACKTRACK),)))
    cause = sim.causes[0]
    drops = np.flatnonzero(np.diff(sim.subtask) < 0)
    assert len(drops) == 1 and cause.t_start <= sim.t[drops[0]] <= cause.t_end
    win = (sim.t >= cause.t_start) & (sim.t <= cause.t_end)
    assert _closure(sim)[win].min() < 0.25  # the hand let go of the can
    assert sim.subtask[-1] == 5


def test_incomplete_ends_before_the_last_step() -> None:
    sim = simulate_episode(EpisodeSpec(seed=3, defects=(parse_defect("incomplete:8-8.5"),)))
    assert sim.n_frames == round(8.5 * 30)
    assert sim.subtask.max() < 5 and 5 not in sim.step_starts


def test_impossible_windows_are_refused() -> None:
    with pytest.raises(SpecError, match="ends after the episode"):
        simulate_episode(EpisodeSpec(seed=1, defects=(parse_defect("jerk:40-42"),)))
    with pytest.raises(ValueError, match="unknown defect kind"):
        parse_defect("wobble:1-2")
    with pytest.raises(ValueError, match="end after it starts"):
        parse_defect("stall:3-2")


# --- real-time pace ---------------------------------------------------------------------

def test_realtime_paces_and_grows_while_writing(tmp_path: Path) -> None:
    folder = tmp_path / "live"
    data = folder / "data.json"
    sizes: list[tuple[int, bool]] = []
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            if data.exists():
                raw = data.read_bytes()
                sizes.append((len(raw), raw.endswith(b"\n]\n}")))
            time.sleep(0.03)

    th = threading.Thread(target=watch)
    th.start()
    t0 = time.monotonic()
    try:
        write_episode(EpisodeSpec(seed=3, duration=1.0, images=False), folder, realtime=True)
    finally:
        elapsed = time.monotonic() - t0
        done.set()
        th.join()
    assert elapsed >= 0.9
    open_sizes = [n for n, ended in sizes if not ended]
    assert len(set(open_sizes)) >= 3  # seen unterminated, growing
    assert data.read_bytes().endswith(b"\n]\n}")


# --- task folder, labels, command -------------------------------------------------------

def test_simulated_task_folder_and_labels(tmp_path: Path) -> None:
    res = simulate(tmp_path / "task", n_good=1, n_bad=6, n_experts=1, seed=3, images=False,
                   fps=10.0)
    task = load_task(tmp_path / "task" / "task.toml")
    assert task.robot == "g1_inspire" and len(task.plan) == 5
    assert task.reference is not None and task.reference.episode is not None
    assert (task.reference.episode / "data.json").is_file()
    ref = res.episodes[0][1]
    assert [f.subtask for f in task.reference.frames] == [1, 2, 3, 4, 5, 5]
    assert all(0.0 <= f.t <= ref.n_frames / 10 for f in task.reference.frames)
    rows = read_labels(tmp_path / "task" / "labels.csv")
    sims = {Path(p.folder).name: s for p, s in res.episodes if p.role == "operator"}
    assert {r["episode"] for r in rows} == set(sims)
    assert {r["cause"] for r in rows if r["label"] == "bad"} == {k.value for k in DefectKind}
    for r in rows:
        sim = sims[r["episode"]]
        assert r["label"] == sim.label
        if r["label"] == "good":
            assert r["cause"] == r["t_start"] == r["t_end"] == ""
            continue
        (cause,) = sim.causes
        assert r["cause"] == cause.kind.value
        assert float(r["t_start"]) == pytest.approx(cause.t_start, abs=0.005)
        assert float(r["t_end"]) == pytest.approx(cause.t_end, abs=0.005)
        assert 0 < float(r["t_start"]) < float(r["t_end"]) <= sim.n_frames / 10 + 0.005


def test_two_defects_give_two_label_rows(tmp_path: Path) -> None:
    simulate(tmp_path / "t", n_good=0, n_bad=1, n_experts=0, images=False, fps=10.0,
             defects=(parse_defect("stall:2-4"), parse_defect("jerk:9-10")))
    rows = read_labels(tmp_path / "t" / "labels.csv")
    assert [(r["cause"], r["t_start"], r["t_end"]) for r in rows] == [
        ("stall", "2.00", "4.00"), ("jerk", "9.00", "10.00")]


def test_command_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main([str(out), "--episodes", "1", "--experts", "0", "--no-images",
                 "--duration", "1.5", "--defect", "chatter:0.3-1.0"]) == 0
    assert read_labels(out / "labels.csv")[0]["cause"] == "chatter"
    assert main([str(out), "--episodes", "1", "--experts", "0"]) == 2  # already there
    assert main([str(tmp_path / "x"), "--fps", "0"]) == 2
    assert main([str(tmp_path / "x"), "--task", str(tmp_path / "none.toml")]) == 2
    with pytest.raises(SystemExit) as exc:
        main([str(tmp_path / "x"), "--defect", "nonsense"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "unknown defect kind" in err and "no such task" in err


# --- the committed samples --------------------------------------------------------------

@pytest.mark.skipif(not SAMPLES.is_dir(), reason="sample_episodes/pick_can not generated")
def test_sample_task_folder() -> None:
    task = load_task(SAMPLES / "task.toml")
    assert task.name == "pick_can" and task.robot == "g1_inspire" and len(task.plan) == 5
    assert task.reference is not None and task.reference.episode is not None
    ref = read_unitree_episode(task.reference.episode, robot=task.robot)
    assert ref.status is EpisodeState.COMPLETE and "color_0" in ref.frames
    assert all(f.t <= ref.duration for f in task.reference.frames)
    experts = sorted((SAMPLES / "experts").glob("episode_*"))
    assert len(experts) == 5
    rows = read_labels(SAMPLES / "labels.csv")
    episodes = sorted(p.name for p in SAMPLES.glob("episode_*"))
    assert sorted({r["episode"] for r in rows}) == episodes
    assert {r["cause"] for r in rows if r["label"] == "bad"} == {k.value for k in DefectKind}
    assert any(r["label"] == "good" for r in rows)
    for name in episodes:
        ep = read_unitree_episode(SAMPLES / name, robot=task.robot)
        assert ep.status is EpisodeState.COMPLETE and len(ep.frames["color_0"]) > 0
    for f in task.reference.frames:  # every captioned instant has its image
        cam = ref.frames["color_0"]
        assert abs(cam.times()[cam.nearest(f.t)] - f.t) < 1e-6
