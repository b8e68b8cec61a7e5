"""``dqaf-tui analyze``: the JSON lines, the exit codes, ``--out`` and the summary table
(``interfaces.md``), through ``dqaf_tui.cli.main`` on a simulated task folder."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.cli import main
from dqaf_tui.simulate import simulate

EPISODE_KEYS = {"id", "path", "format", "task", "operator", "duration_s", "frames", "fps",
                "status"}
SEGMENT_KEYS = {"index", "t_start", "t_end", "metrics", "status"}
TRACE_KEYS = {"t", "progress", "subtask", "completion", "rationale", "anomaly", "source"}
EVIDENCE_KEYS = {"id", "kind", "metric", "value", "threshold", "status", "severity",
                 "t_start", "t_end", "subtask"}


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A task folder: task.toml (reference: experts/episode_0001), episode_0001 (stall),
    episode_0002 (good), episode_0003 (chatter)."""
    out = tmp_path_factory.mktemp("analyze") / "pick"
    simulate(out, n_good=1, n_bad=2, n_experts=1, images=False, seed=5)
    return out


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main(["analyze", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def lines(out: str) -> list[dict]:
    return [json.loads(x) for x in out.splitlines() if x.strip()]


def test_json_lines_in_input_order_with_every_field(folder: Path, capsys) -> None:
    order = ["episode_0003", "episode_0001", "episode_0002"]
    code, out, err = run(capsys, *(folder / n for n in order), "--json", "--no-vlm",
                         "--operator", "alice")
    assert code == 0, err
    reports = lines(out)
    assert [r["episode"]["id"] for r in reports] == order
    for r in reports:
        assert r["schema_version"] == 1
        ep = r["episode"]
        assert set(ep) >= EPISODE_KEYS
        assert ep["format"] == "unitree_json" and ep["task"] == "pick_can"
        assert ep["operator"] == "alice" and ep["status"] == "complete"
        assert ep["fps"] == 30.0 and ep["frames"] > 0
        assert ep["duration_s"] == pytest.approx(ep["frames"] / ep["fps"], abs=1e-3)
        q = r["quality"]
        assert 0 <= q["score"] <= 10 and 0 <= q["telemetry_score"] <= 10
        assert set(METRICS) <= set(q["subscores"])
        assert list(r["metrics"]) == list(METRICS)
        assert r["thresholds"]["source"] == "uncalibrated"
        assert set(r["thresholds"]["values"]) == set(METRICS)
        assert r["segments"] and all(set(s) >= SEGMENT_KEYS for s in r["segments"])
        assert [s["index"] for s in r["segments"]] == list(range(len(r["segments"])))
        assert r["semantic_trace"] and all(set(u) >= TRACE_KEYS for u in r["semantic_trace"])
        assert all(u["source"] == "kinematic" for u in r["semantic_trace"])
        ids = [e["id"] for e in r["evidence"]]
        assert ids == [f"E{k}" for k in range(1, len(ids) + 1)]
        assert all(set(e) >= EVIDENCE_KEYS for e in r["evidence"])
        assert set(r["errors"]) == {"major", "minor"}
        assert r["verdict"] in ("pass", "fail")
        assert r["feedback"]
        for f in r["feedback"]:
            assert {"what", "where", "change", "evidence"} <= set(f)
            assert set(f["evidence"]) <= set(ids)
        prov = r["provenance"]
        assert prov["version"] and prov["semantic_backend"] == "kinematic"
        assert prov["feedback_backend"] == "template"
        assert {"telemetry", "semantic", "feedback", "total"} <= set(prov["timings_ms"])
    by_id = {r["episode"]["id"]: r for r in reports}
    assert any(e["metric"] == "gripper_chatter" and e["severity"] == "major"
               for e in by_id["episode_0003"]["evidence"])
    assert by_id["episode_0001"]["errors"]["major"] >= 1       # the stall
    assert by_id["episode_0002"]["errors"]["major"] == 0       # the good one
    assert "Traceback" not in err


def test_folder_is_searched_in_natural_order(folder: Path, capsys) -> None:
    code, out, _ = run(capsys, folder, "--json", "--no-vlm")
    assert code == 0
    paths = [Path(r["episode"]["path"]).relative_to(folder).as_posix() for r in lines(out)]
    assert paths == ["episode_0001", "episode_0002", "episode_0003", "experts/episode_0001"]


def test_unreadable_episode_exit_1_and_the_others_still_printed(
        folder: Path, tmp_path: Path, capsys) -> None:
    broken = tmp_path / "episode_0002"
    broken.mkdir()
    (broken / "data.json").write_text('{\n"info": {"image": {"fps": 30}}, "data": [{"idx": 0,')
    shutil.copytree(folder / "episode_0002", tmp_path / "episode_0009")
    code, out, err = run(capsys, folder / "episode_0001", broken, tmp_path / "nothing-here",
                         tmp_path / "episode_0009", "--json", "--no-vlm",
                         "--task", folder / "task.toml")
    assert code == 1
    reports = lines(out)
    assert len(reports) == 4
    assert "error" not in reports[0] and "error" not in reports[3]
    assert reports[0]["episode"]["id"] == "episode_0001"
    assert reports[3]["episode"]["id"] == "episode_0009"
    for bad, name in ((reports[1], "episode_0002"), (reports[2], "nothing-here")):
        assert bad["error"] and bad["episode"]["id"] == name
        assert set(bad) == {"schema_version", "episode", "error"}
    assert "no such file or folder" in reports[2]["error"]
    assert "Traceback" not in err
    assert "episode_0002" in err  # the failure is also reported on stderr


def test_a_data_json_that_is_a_folder_is_reported_not_skipped(
        folder: Path, tmp_path: Path, capsys) -> None:
    odd = tmp_path / "tree" / "episode_0005" / "data.json"
    odd.mkdir(parents=True)
    shutil.copytree(folder / "episode_0002", tmp_path / "tree" / "episode_0006")
    code, out, err = run(capsys, tmp_path / "tree", "--no-vlm", "--task", folder / "task.toml")
    assert code == 1
    assert "episode_0005" in out and "episode_0006" in out
    assert f"{odd}: is a directory, not a file" in err


def test_a_take_too_short_to_judge_says_so_in_the_table(
        folder: Path, tmp_path: Path, capsys, monkeypatch) -> None:
    monkeypatch.setenv("COLUMNS", "200")  # one line per row
    cut = tmp_path / "episode_0007"
    cut.mkdir()
    raw = (folder / "episode_0002" / "data.json").read_bytes()
    (cut / "data.json").write_bytes(raw[:len(raw) // 40])  # a few frames, unterminated
    code, out, _ = run(capsys, cut, "--no-vlm", "--task", folder / "task.toml")
    assert code == 0
    (row,) = [line for line in out.splitlines() if "episode_0007" in line]
    assert "cannot judge: redo" in row
    assert "cannot be judged: the recording holds" in row and "too short to judge" in row


def test_missing_task_file_is_a_usage_error(folder: Path, tmp_path: Path, capsys) -> None:
    code, out, err = run(capsys, folder / "episode_0002", "--task", tmp_path / "nope.toml",
                         "--json", "--no-vlm")
    assert code == 2 and out == ""
    assert "nope.toml" in err and "Traceback" not in err


def test_bad_task_file_names_the_problem(folder: Path, tmp_path: Path, capsys) -> None:
    task = tmp_path / "task.toml"
    task.write_text('name = "x"\nrobto = "g1_inspire"\n')
    code, out, err = run(capsys, folder / "episode_0002", "--task", task, "--json",
                         "--no-vlm")
    assert code == 1
    (line,) = lines(out)
    assert "unknown key 'robto'" in line["error"] and "Traceback" not in err


@pytest.mark.parametrize("argv", [["--bogus"], [], ["--out"]])
def test_bad_options_exit_2(folder: Path, capsys, argv: list[str]) -> None:
    paths = [] if argv == [] else [str(folder / "episode_0002")]
    with pytest.raises(SystemExit) as exc:
        main(["analyze", *paths, *argv])
    assert exc.value.code == 2
    _, err = capsys.readouterr()
    assert "usage" in err and "Traceback" not in err


def test_out_writes_one_file_per_episode(folder: Path, tmp_path: Path, capsys) -> None:
    out_dir = tmp_path / "reports"
    code, out, _ = run(capsys, folder, "--json", "--no-vlm", "--out", out_dir)
    assert code == 0
    reports = lines(out)
    files = sorted(p.name for p in out_dir.iterdir())
    assert len(files) == len(reports) == 4   # two episodes are named episode_0001
    assert "episode_0002.json" in files and "episode_0003.json" in files
    written = json.loads((out_dir / "episode_0003.json").read_text())
    printed = next(r for r in reports if r["episode"]["id"] == "episode_0003")
    for key in ("metrics", "segments", "evidence", "errors", "verdict", "quality"):
        assert written[key] == printed[key]


def test_summary_table_without_json(folder: Path, capsys) -> None:
    code, out, err = run(capsys, folder / "episode_0002", folder / "episode_0003", "--no-vlm")
    assert code == 0
    assert "episode_0002" in out and "episode_0003" in out
    assert "score" in out and "verdict" in out and "pass" in out
    assert not out.lstrip().startswith("{")           # a table, not JSON
    assert "Traceback" not in err


def without_timings(reports: list[dict]) -> list[dict]:
    for r in reports:
        r.get("provenance", {}).pop("timings_ms", None)
    return reports


def test_parallel_jobs_give_the_same_lines_in_the_same_order(
        folder: Path, tmp_path: Path, capsys) -> None:
    broken = tmp_path / "episode_0005"
    broken.mkdir()
    (broken / "data.json").write_text("[")
    paths = [folder / "episode_0003", broken, folder, folder / "episode_0002"]
    code1, out1, _ = run(capsys, *paths, "--json", "--no-vlm", "--jobs", "1")
    code2, out2, err2 = run(capsys, *paths, "--json", "--no-vlm", "--jobs", "3")
    assert code1 == code2 == 1
    one, three = without_timings(lines(out1)), without_timings(lines(out2))
    assert len(one) == 7 and "error" in one[1]
    assert three == one
    assert "Traceback" not in err2


@pytest.mark.parametrize("jobs", ["-1", "two"])
def test_bad_jobs_value_exits_2(folder: Path, capsys, jobs: str) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["analyze", str(folder), "--jobs", jobs])
    assert exc.value.code == 2
