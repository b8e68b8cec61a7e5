"""``export --lerobot``: accepted episodes of the raw sample and of the real LeRobot v2.1
dataset, trimmed of their idle ends, read back with our own LeRobot reader: the kept
episodes' rows are the source's kept rows, their metrics the source's over those rows,
timestamps start at 0, the layout passes the schema check, and two runs give the same
bytes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.cli import main
from dqaf_tui.curation.lerobot_schema import problems
from dqaf_tui.curation.trim import kept_span
from dqaf_tui.episode import Episode
from dqaf_tui.sources.detect import discover
from dqaf_tui.sources.lerobot import LeRobotDataset
from dqaf_tui.store import Store
from dqaf_tui.task import Task, default_task, load_task

SAMPLE = Path(__file__).resolve().parents[2] / "sample_episodes" / "pick_can"
pytestmark = pytest.mark.slow


def run(*argv: str) -> int:
    return main([str(a) for a in argv])


def assess_first(root: Path, state: Path, tmp: Path, *extra: str) -> None:
    """Assess the tree into its store (a plain manifest export)."""
    assert run("export", root, "--state-dir", state, "--no-vlm", "--out", tmp / "m.jsonl",
               *extra) == 0


def decide(state: Path, decisions: dict[str, str]) -> None:
    with Store.open(state) as store:
        for key, action in decisions.items():
            store.record_decision(key, action, operator="ana", feedback_shown=True)


def reports(state: Path) -> dict[str, dict]:
    with Store.open(state) as store:
        return {row.key: store.latest_assessment(row.key).report for row in store.episodes()
                if store.latest_assessment(row.key) is not None}


def sliced(ep: Episode, start: int, stop: int) -> Episode:
    """The source episode over rows [start, stop), as float32 values (what the export
    stores), time from the first kept row."""
    sl = slice(start, stop)
    return Episode(id=ep.id, path=ep.path, source_format=ep.source_format, robot=ep.robot,
                   fps=ep.fps, t=ep.t[sl] - ep.t[start],
                   state=ep.state[sl].astype(np.float32).astype(np.float64),
                   command=ep.command[sl].astype(np.float32).astype(np.float64))


def same_metrics(a: dict, b: dict) -> None:
    """Equal to the report's 6 decimals (one frame more or less moves ldlj by ~4e-4)."""
    assert a.keys() == b.keys() and any(v is not None for v in a.values())
    for name in a:
        if a[name] is None or b[name] is None:
            assert a[name] == b[name], name
        else:
            assert a[name] == pytest.approx(b[name], rel=1e-6, abs=1e-6), name


def check_readback(out: Path, manifest: dict, sources: dict[str, Episode],
                   task: Task, report_of: dict[str, dict]) -> None:
    ds = LeRobotDataset(out)
    exported = {h.index: h.load() for h in ds}
    assert sorted(exported) == list(range(len(manifest["kept"])))
    for row in manifest["kept"]:
        ep = exported[row["episode_index"]]
        src = sources[row["key"]]
        trim = report_of[row["key"]]["trim"]
        span = kept_span(src.t, trim["cut_start_s"], trim["cut_end_s"])
        assert (row["cut_start_frames"], row["frames"]) == (span.start, span.kept)
        assert ep.n_frames == src.n_frames - span.cut_start - span.cut_end
        assert ep.robot.name == src.robot.name
        assert ep.t[0] == 0.0 and np.allclose(ep.t, np.arange(ep.n_frames) / src.fps,
                                              atol=1e-6)
        want = sliced(src, span.start, span.stop)
        assert np.array_equal(ep.state, want.state) and np.array_equal(ep.command,
                                                                       want.command)
        same_metrics(assess(ep, task).metrics, assess(want, task).metrics)


def test_raw_sample_accepted_trimmed(tmp_path: Path) -> None:
    state = tmp_path / "state"
    assess_first(SAMPLE, state, tmp_path)
    decide(state, {"episode_0002": "accept", "episode_0004": "accept",
                   "episode_0007": "accept", "episode_0003": "redo"})
    out = tmp_path / "ds"
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--accepted",
               "--trim-idle", "--lerobot", out) == 0
    manifest = json.loads((out / "meta" / "dqaf_manifest.json").read_text())
    assert [r["key"] for r in manifest["kept"]] == ["episode_0002", "episode_0004",
                                                    "episode_0007"]
    assert all(r["decision"] == "accept" for r in manifest["kept"])
    why = {d["key"]: d["reason"] for d in manifest["dropped"]}
    assert why["episode_0003"].startswith("decision is redo")
    assert why["episode_0001"].startswith("no decision")
    assert manifest["frames_cut"] > 0      # the sample's episodes have idle ends
    assert problems(out) == []
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 30
    names = info["features"]["observation.state"]["names"]
    assert names[0] == "kLeftShoulderPitch" and len(names) == 26
    assert "observation.images.color_0" in info["features"]
    rep = reports(state)
    sources = {k: discover(SAMPLE / k)[0].load() for k in rep if k.startswith("episode_")}
    check_readback(out, manifest, sources, load_task(SAMPLE / "task.toml"), rep)
    # the assessment travels along as episode metadata
    import pyarrow.parquet as pq

    meta = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    cols = meta.to_pydict()
    assert cols["dqaf/source_key"] == ["episode_0002", "episode_0004", "episode_0007"]
    assert cols["dqaf/score"] == [r["score"] for r in manifest["kept"]]
    assert cols["dqaf/decision"] == ["accept"] * 3
    # a second run gives the same bytes (parquet, metadata, manifest and video)
    again = tmp_path / "again"
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--accepted",
               "--trim-idle", "--lerobot", again, "--out", tmp_path / "kept.jsonl") == 0
    listed = [json.loads(x)["key"] for x in (tmp_path / "kept.jsonl").read_text().splitlines()]
    assert sorted(listed) == ["episode_0002", "episode_0004", "episode_0007"]
    files = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert files == sorted(p.relative_to(again) for p in again.rglob("*") if p.is_file())
    assert any(f.suffix == ".mp4" for f in files)
    for f in files:
        assert (out / f).read_bytes() == (again / f).read_bytes(), f


@pytest.mark.realdata
def test_real_lerobot_v21_accepted_trimmed(real_data_dir: Path, tmp_path: Path) -> None:
    state = tmp_path / "state"
    sel = ("--episodes", "0-4")
    assess_first(real_data_dir, state, tmp_path, *sel)
    decide(state, {"episode_000000": "accept", "episode_000001": "accept",
                   "episode_000002": "accept", "episode_000004": "accept",
                   "episode_000003": "redo"})
    out = tmp_path / "ds21"
    assert run("export", real_data_dir, "--state-dir", state, "--no-vlm", "--accepted",
               "--trim-idle", "--lerobot", out, "--lerobot-version", "2.1", *sel) == 0
    manifest = json.loads((out / "meta" / "dqaf_manifest.json").read_text())
    # episode 0 has no video: a LeRobot dataset needs every camera in every episode
    assert [r["key"] for r in manifest["kept"]] == ["episode_000001", "episode_000002",
                                                    "episode_000004"]
    why = {d["key"]: d["reason"] for d in manifest["dropped"]}
    assert why["episode_000000"].startswith("no images for camera cam_high")
    assert why["episode_000003"].startswith("decision is redo")
    assert problems(out) == []
    assert (out / "meta" / "episodes_stats.jsonl").is_file()
    assert not (out / "meta" / "episodes").exists()
    source = {h.id: h.load() for h in LeRobotDataset(real_data_dir)}
    check_readback(out, manifest, source, default_task(), reports(state))
    # the video was cut to the kept frames: one frame per kept row
    ds = LeRobotDataset(out)
    for h in ds:
        ep = h.load()
        assert len(ep.frames["cam_high"].times()) == ep.n_frames
    # telemetry only keeps episode 0, and v3.0 is written by default
    flat = tmp_path / "flat"
    assert run("export", real_data_dir, "--state-dir", state, "--no-vlm", "--accepted",
               "--no-video", "--lerobot", flat, *sel) == 0
    m2 = json.loads((flat / "meta" / "dqaf_manifest.json").read_text())
    assert [r["key"] for r in m2["kept"]] == ["episode_000000", "episode_000001",
                                              "episode_000002", "episode_000004"]
    assert [r["frames"] for r in m2["kept"]] == [r["source_frames"] for r in m2["kept"]]
    assert problems(flat) == [] and not (flat / "videos").exists()


def test_usage_errors(tmp_path: Path, capsys) -> None:
    state = tmp_path / "state"
    assert run("export", SAMPLE, "--state-dir", state, "--trim-idle") == 2
    assert "--trim-idle goes with --lerobot" in capsys.readouterr().err
    assert run("export", SAMPLE, "--state-dir", state, "--lerobot", SAMPLE / "ds") == 2
    assert "must not be inside" in capsys.readouterr().err
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "notes.txt").write_text("mine")
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--verdict", "pass",
               "--lerobot", taken) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert (taken / "notes.txt").read_text() == "mine"
    # an earlier export is replaced only when asked
    first = tmp_path / "first"
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--no-video",
               "--lerobot", first) == 0
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--no-video",
               "--verdict", "pass", "--lerobot", first) == 2
    capsys.readouterr()
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--no-video",
               "--verdict", "pass", "--lerobot", first, "--overwrite") == 0
    kept = json.loads((first / "meta" / "dqaf_manifest.json").read_text())["kept"]
    assert kept and all(r["verdict"] == "pass" for r in kept)
    assert not (tmp_path / ".first.partial").exists()
    # nothing accepted: no empty dataset, the reasons instead
    assert run("export", SAMPLE, "--state-dir", state, "--no-vlm", "--accepted",
               "--lerobot", tmp_path / "none") == 1
    assert "no episode to export: 13 left out (13 x no decision)" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_mcap_and_lerobot_v30_inputs_keep_their_frames(tmp_path: Path) -> None:
    """Each video frame of the export is the source's image of that row: an MCAP image
    topic (a camera named after its topic) and a LeRobot v3.0 video shared by two
    episodes, cut to the kept rows (``read_code`` tells which frame it is)."""
    from fixtures_writers import (
        G1_INSPIRE,
        frame_number,
        read_code,
        synthetic_episode,
        write_lerobot,
        write_mcap,
    )

    mc = tmp_path / "mcap"
    write_mcap(mc / "take.mcap", synthetic_episode(n=24, seed=3), list(G1_INSPIRE.joint_names),
               image_topic="/camera/head/compressed")
    lr = tmp_path / "lerobot"
    write_lerobot(lr / "ds", [synthetic_episode(n=30, seed=1), synthetic_episode(n=36, seed=2)],
                  version="v3.0", video_episodes=[0, 1], per_file=2)
    expected = {"take": [list(range(24))],
                "ds": [[frame_number(0, j) for j in range(30)],
                       [frame_number(1, j) for j in range(36)]]}
    for name, root in (("take", mc), ("ds", lr)):
        out = tmp_path / f"out_{name}"
        assert run("export", root, "--state-dir", tmp_path / f"s_{name}", "--no-vlm",
                   "--lerobot", out) == 0
        assert problems(out) == []
        manifest = json.loads((out / "meta" / "dqaf_manifest.json").read_text())
        assert len(manifest["kept"]) == len(expected[name]), manifest["dropped"]
        for h in LeRobotDataset(out):
            ep = h.load()
            (cam,) = ep.frames.values()
            codes = [read_code(cam.read(j, max_side=None)) for j in range(ep.n_frames)]
            assert codes == expected[name][h.index]
    info = json.loads((tmp_path / "out_take" / "meta" / "info.json").read_text())
    assert "observation.images.camera_head_compressed" in info["features"]
