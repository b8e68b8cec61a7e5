"""``dqaf-tui calibrate``: thresholds and provenance written into a task file that keeps
everything else, deterministic, with a warning under 5 experts and floors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fixtures_writers import synthetic_episode, write_lerobot

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.cli import main
from dqaf_tui.simulate import simulate
from dqaf_tui.task import load_task

TASK_TEXT = """# Pick task of the station (hand-written header comment)
name = "pick_can"   # the task's short name
description = "Pick up the red can."
robot = "g1_inspire"
plan = ["Reach", "Grasp", "Lift", "Put down", "Release"]

# coaching is read by the feedback writer
coaching = "Move smoothly."

[analysis]
segment_seconds = 2.5  # keep in step with the experts
"""


@pytest.fixture(scope="module")
def experts(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Six simulated expert episodes (``experts/episode_0001..6``), no images."""
    out = tmp_path_factory.mktemp("calibrate") / "pick"
    simulate(out, n_good=0, n_bad=0, n_experts=6, images=False, seed=21)
    return out / "experts"


@pytest.fixture
def task_file(tmp_path: Path) -> Path:
    p = tmp_path / "task.toml"
    p.write_text(TASK_TEXT, encoding="utf-8")
    return p


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main(["calibrate", *map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def test_writes_thresholds_with_provenance(experts: Path, task_file: Path, capsys) -> None:
    code, _, err = run(capsys, experts, "--task", task_file)
    assert code == 0, err
    assert "warning" not in err
    th = load_task(task_file).thresholds
    assert th is not None and th.source == "calibrated"
    assert th.n_experts == 6 and th.percentile == 95.0 and th.version
    assert len(th.experts) == 6 and len(set(th.experts)) == 6
    assert all(not Path(e).is_absolute() for e in th.experts)
    assert all((task_file.parent / e).resolve().is_dir() for e in th.experts)
    for key, level in (("episode", th.episode), ("segment", th.segment)):
        assert set(level) == set(METRICS)
        for name, lv in level.items():
            assert lv.threshold >= METRICS[name].threshold_floor[key] > 0
            assert lv.spread >= METRICS[name].spread_floor[key] > 0
    assert th.segment_seconds == 2.5


def test_keeps_the_rest_of_the_file(experts: Path, task_file: Path, capsys) -> None:
    assert run(capsys, experts, "--task", task_file)[0] == 0
    text = task_file.read_text(encoding="utf-8")
    assert text.startswith(TASK_TEXT.rstrip("\n"))
    assert "# coaching is read by the feedback writer" in text
    assert "# keep in step with the experts" in text
    task = load_task(task_file)
    assert task.name == "pick_can" and task.coaching == "Move smoothly."
    assert task.plan == ["Reach", "Grasp", "Lift", "Put down", "Release"]


def test_rerun_is_byte_identical_and_replaces_old_thresholds(
        experts: Path, task_file: Path, capsys) -> None:
    assert run(capsys, experts, "--task", task_file)[0] == 0
    first = task_file.read_bytes()
    assert run(capsys, experts, "--task", task_file)[0] == 0
    assert task_file.read_bytes() == first
    stale = task_file.with_name("stale.toml")
    stale.write_text(TASK_TEXT + "\n[thresholds]\nsource = \"manual\"\n"
                     "[thresholds.segment]\nldlj = { threshold = 99.0, spread = 1.0 }\n")
    assert run(capsys, experts, "--task", stale)[0] == 0
    assert stale.read_bytes() == first
    assert not list(task_file.parent.glob("*.tmp"))


def test_other_experts_give_other_thresholds(experts: Path, task_file: Path, capsys) -> None:
    assert run(capsys, experts, "--task", task_file)[0] == 0
    all_six = load_task(task_file).thresholds
    paths = sorted(experts.iterdir())[:5]
    assert run(capsys, *paths, "--task", task_file)[0] == 0
    five = load_task(task_file).thresholds
    assert five is not None and all_six is not None
    assert five.n_experts == 5 and five.experts != all_six.experts
    assert five.segment != all_six.segment or five.episode != all_six.episode


def test_warns_under_five_experts(experts: Path, task_file: Path, capsys) -> None:
    paths = sorted(experts.iterdir())[:3]
    code, _, err = run(capsys, *paths, "--task", task_file)
    assert code == 0
    assert "warning: only 3 expert episodes" in err
    th = load_task(task_file).thresholds
    assert th is not None and th.n_experts == 3
    code, out, _ = capsys_analyze(capsys, paths[0], task_file)
    report = json.loads(out)
    assert report["thresholds"]["source"] == "calibrated"
    assert any("only 3 expert episodes" in n for n in report["thresholds"]["notes"])


def capsys_analyze(capsys, path: Path, task_file: Path) -> tuple[int, str, str]:
    code = main(["analyze", str(path), "--task", str(task_file), "--json", "--no-vlm"])
    out, err = capsys.readouterr()
    return code, out, err


def test_floors_keep_a_never_triggered_metric_nonzero(
        experts: Path, task_file: Path, capsys) -> None:
    """Experts never come near a joint limit (saturation 0 everywhere): the threshold is
    the floor, not 0, so a brief contact is no violation while a pinned joint is."""
    assert run(capsys, experts, "--task", task_file)[0] == 0
    th = load_task(task_file).thresholds
    assert th is not None
    sat = METRICS["action_saturation"]
    for key, level in (("episode", th.episode), ("segment", th.segment)):
        assert level["action_saturation"].threshold == sat.threshold_floor[key]
        assert level["action_saturation"].spread == sat.spread_floor[key]
        # and the calibration says that the floor, not the experts, set it
        assert any(f.startswith(f"action_saturation.{key}: ") and "are 0" in f
                   for f in th.floored), th.floored
    code, out, _ = capsys_analyze(capsys, sorted(experts.iterdir())[0], task_file)
    report = json.loads(out)
    assert code == 0 and report["errors"]["major"] == 0
    assert all(s["status"]["action_saturation"] == "ok" for s in report["segments"])


def test_unreadable_expert_is_reported_and_the_rest_used(
        experts: Path, task_file: Path, tmp_path: Path, capsys) -> None:
    broken = tmp_path / "broken"
    broken.mkdir()
    (broken / "data.json").write_text("not json")
    paths = sorted(experts.iterdir())[:5]
    code, _, err = run(capsys, *paths, broken, "--task", task_file)
    assert code == 1
    assert "broken" in err and "Traceback" not in err
    th = load_task(task_file).thresholds
    assert th is not None and th.n_experts == 5


def test_no_readable_expert_leaves_the_file_alone(task_file: Path, tmp_path: Path,
                                                  capsys) -> None:
    code, _, err = run(capsys, tmp_path / "missing", "--task", task_file)
    assert code == 1 and "thresholds unchanged" in err
    assert task_file.read_text(encoding="utf-8") == TASK_TEXT


def test_missing_task_file_is_a_usage_error(experts: Path, tmp_path: Path, capsys) -> None:
    code, _, err = run(capsys, experts, "--task", tmp_path / "nope.toml")
    assert code == 2 and "nope.toml" in err and "Traceback" not in err
    with pytest.raises(SystemExit) as exc:
        main(["calibrate", str(experts)])             # --task is required
    assert exc.value.code == 2


def test_lerobot_experts_are_named_per_episode(tmp_path: Path, capsys) -> None:
    root = write_lerobot(tmp_path / "ds", [synthetic_episode(n=120, seed=s) for s in range(3)])
    task = tmp_path / "task.toml"
    task.write_text(TASK_TEXT, encoding="utf-8")
    assert run(capsys, root, "--task", task)[0] == 0
    th = load_task(task).thresholds
    assert th is not None
    assert th.experts == [f"ds#episode_{i:06d}" for i in range(3)]


def test_chooses_representative_references_when_the_task_lists_none(
        experts: Path, task_file: Path, capsys) -> None:
    code, _, err = run(capsys, experts, "--task", task_file)
    assert code == 0 and "references written to" in err
    ref = load_task(task_file).reference
    assert ref is not None and ref.episode is not None and len(ref.episodes) == 2
    chosen = [ref.episode, *ref.episodes]
    assert len(set(chosen)) == 3
    assert all(p.resolve().parent == experts.resolve() and p.is_dir() for p in chosen)
    # the most typical one comes first: the least total distance to the others
    from dqaf_tui.analysis.reference_choice import distances
    from dqaf_tui.sources.detect import discover

    eps = [h.load() for h in discover(experts)]
    d = distances(eps)
    assert ref.episode.name == eps[int(np.argmin(d.sum(axis=1)))].id
    # and the assessments then use three references without a warning
    first = sorted(experts.iterdir())[0]
    code, _, err = capsys_analyze(capsys, first, task_file)
    assert code == 0 and "only one reference" not in err


def test_keeps_references_the_task_lists(experts: Path, task_file: Path, capsys) -> None:
    names = sorted(p.name for p in experts.iterdir())
    task_file.write_text(TASK_TEXT + f'\n[reference]\nepisode = "{experts / names[0]}"\n'
                         f'episodes = ["{experts / names[5]}"]\n', encoding="utf-8")
    code, _, err = run(capsys, experts, "--task", task_file)
    assert code == 0 and "unchanged" in err
    ref = load_task(task_file).reference
    assert [p.name for p in [ref.episode, *ref.episodes]] == [names[0], names[5]]


def test_the_captioned_reference_stays_first(experts: Path, task_file: Path, capsys) -> None:
    names = sorted(p.name for p in experts.iterdir())
    task_file.write_text(TASK_TEXT + f'\n[reference]\nepisode = "{experts / names[3]}"\n',
                         encoding="utf-8")
    assert run(capsys, experts, "--task", task_file, "--references", "4")[0] == 0
    ref = load_task(task_file).reference
    assert ref.episode.name == names[3]
    assert len(ref.episodes) == 3 and names[3] not in {p.name for p in ref.episodes}


def test_no_references_with_zero(experts: Path, task_file: Path, capsys) -> None:
    assert run(capsys, experts, "--task", task_file, "--references", "0")[0] == 0
    assert load_task(task_file).reference is None


def test_says_which_thresholds_fell_back_to_their_floor(
        experts: Path, task_file: Path, capsys) -> None:
    _, _, err = run(capsys, experts, "--task", task_file)
    th = load_task(task_file).thresholds
    assert th.static_min_run_s is not None and th.static_min_run_s >= 1.0
    assert th.floored and all(f.split(":")[0].count(".") == 1 for f in th.floored)
    for f in th.floored:
        assert f"floor used for {f.split(':')[0]}" in " ".join(err.split())
    # and every assessment's report says so too
    code, out, _ = capsys_analyze(capsys, sorted(experts.iterdir())[0], task_file)
    assert code == 0
    notes = json.loads(out)["thresholds"]["notes"]
    assert any(n.startswith("floor used for static_fraction.segment") for n in notes)


def test_analyze_warns_about_a_single_reference(experts: Path, task_file: Path,
                                                capsys) -> None:
    first = sorted(experts.iterdir())[0]
    task_file.write_text(TASK_TEXT + f'\n[reference]\nepisode = "{first}"\n',
                         encoding="utf-8")
    code, _, err = capsys_analyze(capsys, sorted(experts.iterdir())[1], task_file)
    assert code == 0 and "only one reference demonstration" in err
