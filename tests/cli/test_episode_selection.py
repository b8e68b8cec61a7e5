"""``--episodes SPEC``: the grammar, the filter (``dqaf_tui.sources.selection``) and the
commands that take it (``analyze``, ``calibrate``, ``report``/``validate``/``export``
through the store collection), through ``dqaf_tui.cli.main``."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fixtures_writers import synthetic_episode, write_lerobot

from dqaf_tui.analytics.collect import collect
from dqaf_tui.cli import main
from dqaf_tui.errors import UsageError
from dqaf_tui.session import Session
from dqaf_tui.simulate import simulate
from dqaf_tui.sources.detect import discover
from dqaf_tui.sources.selection import (
    format_indices,
    parse_selection,
    select_episodes,
)
from dqaf_tui.store import Store
from dqaf_tui.task import load_task

TASK_TEXT = 'name = "pick_bottle"\nrobot = "g1_inspire"\n'


# --- the grammar ----------------------------------------------------------------------


@pytest.mark.parametrize(("text", "ranges"), [
    ("3", ((3, 3),)),
    ("0", ((0, 0),)),
    ("0-5,9", ((0, 5), (9, 9))),
    (" 0 - 5 , 9 ", ((0, 5), (9, 9))),
    ("4-4", ((4, 4),)),
    ("6-", ((6, None),)),
    ("6 -", ((6, None),)),
    ("9,0-2", ((0, 2), (9, 9))),          # sorted
    ("0-5,3-7", ((0, 7),)),               # overlaps merged
    ("0-2,3", ((0, 3),)),                 # adjacent ranges joined
    ("3,3,3", ((3, 3),)),                 # each episode once
    ("0-5,2-", ((0, None),)),
    ("8-,1,9-10", ((1, 1), (8, None))),
    ("007", ((7, 7),)),
    ("100000-100002", ((100000, 100002),)),
])
def test_valid_forms(text: str, ranges: tuple) -> None:
    sel = parse_selection(text)
    assert sel.ranges == ranges
    assert sel.text == text.strip()


@pytest.mark.parametrize("text", ["", "  ", "5-2", "x", "-1", "-3-4", "1,,2", "1,", ",1",
                                  "1-2-3", "+1", "1.5", "1 2", "a-b", "0x1", "1-x", "\u0661",
                                  "-"])
def test_invalid_forms_are_usage_errors(text: str) -> None:
    with pytest.raises(UsageError, match="invalid episode selection"):
        parse_selection(text)


def test_membership_and_missing() -> None:
    sel = parse_selection("0-3,7,10-")
    assert [i for i in range(14) if i in sel] == [0, 1, 2, 3, 7, 10, 11, 12, 13]
    assert "1" not in sel
    assert sel.missing(range(12)) == []
    assert sel.missing(range(3)) == [(3, 3), (7, 7), (10, None)]
    assert sel.missing([0, 2, 3, 7, 11]) == [(1, 1)]
    assert parse_selection("0-1000000000").missing(range(12)) == [(12, 1000000000)]
    assert str(parse_selection("9, 0-3,2,4")) == "0-4,9"
    assert format_indices([5, 0, 1, 2, 3, 11]) == "0-3,5,11"


# --- the filter -----------------------------------------------------------------------


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A LeRobot v2.1 dataset of 6 short synthetic episodes (indices 0-5)."""
    root = tmp_path_factory.mktemp("sel") / "ds"
    return write_lerobot(root, [synthetic_episode(n=90, seed=s) for s in range(6)])


@pytest.fixture(scope="module")
def xr_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("sel_xr") / "pick"
    simulate(out, n_good=1, n_bad=0, n_experts=1, images=False, seed=3)
    return out


def test_select_keeps_dataset_order(dataset: Path) -> None:
    handles = discover(dataset)
    kept = select_episodes(handles, parse_selection("4,0-1"), dataset)
    assert [h.index for h in kept] == [0, 1, 4]
    assert [h.id for h in kept] == ["episode_000000", "episode_000001", "episode_000004"]
    assert select_episodes(handles, None) == handles


def test_select_missing_index_names_it_and_the_range(dataset: Path) -> None:
    with pytest.raises(UsageError) as exc:
        select_episodes(discover(dataset), parse_selection("2-9"), dataset)
    msg = str(exc.value)
    assert "no episode 6-9" in msg and "0-5" in msg and str(dataset) in msg
    with pytest.raises(UsageError, match="no episode 6 or later"):
        select_episodes(discover(dataset), parse_selection("6-"), dataset)


def test_select_on_other_formats_is_a_usage_error(xr_folder: Path) -> None:
    with pytest.raises(UsageError, match="LeRobot datasets"):
        select_episodes(discover(xr_folder), parse_selection("0"), xr_folder)


def test_unreadable_dataset_passes_through(tmp_path: Path) -> None:
    root = tmp_path / "broken"
    (root / "meta").mkdir(parents=True)
    (root / "meta" / "info.json").write_text("{")
    handles = discover(root)
    assert select_episodes(handles, parse_selection("0"), root) == handles


def test_collect_assesses_only_the_selection(dataset: Path, tmp_path: Path) -> None:
    with Store.open(tmp_path / "state") as store:
        got = collect(dataset, Session(), store, episodes=parse_selection("1,3"))
    assert got.keys == ["episode_000001", "episode_000003"] and got.failures == []


# --- the commands ---------------------------------------------------------------------


def run(capsys: pytest.CaptureFixture[str], *argv: str | Path) -> tuple[int, str, str]:
    code = main([*map(str, argv)])
    out, err = capsys.readouterr()
    return code, out, err


def ids(out: str) -> list[str]:
    return [json.loads(x)["episode"]["id"] for x in out.splitlines() if x.strip()]


@pytest.fixture
def task_file(tmp_path: Path) -> Path:
    p = tmp_path / "task.toml"
    p.write_text(TASK_TEXT, encoding="utf-8")
    return p


@pytest.mark.parametrize("command", ["analyze", "calibrate", "report", "validate", "export"])
@pytest.mark.parametrize("spec", ["5-2", "x", "", "-1"])
def test_bad_syntax_exits_2_with_usage(command: str, spec: str, dataset: Path, tmp_path: Path,
                                       capsys) -> None:
    extra = {"calibrate": ["--task", str(tmp_path / "t.toml")],
             "validate": ["--labels", str(tmp_path / "l.csv")]}.get(command, [])
    with pytest.raises(SystemExit) as exc:
        main([command, str(dataset), *extra, "--episodes", spec])
    assert exc.value.code == 2
    _, err = capsys.readouterr()
    assert "usage" in err and "argument --episodes: invalid episode selection" in err
    assert "Traceback" not in err


def test_analyze_on_a_non_dataset_exits_2(xr_folder: Path, capsys) -> None:
    code, out, err = run(capsys, "analyze", xr_folder, "--episodes", "0", "--json",
                         "--no-vlm")
    assert code == 2 and out == ""
    assert "LeRobot datasets" in err and "Traceback" not in err


def test_export_and_report_with_a_selection(dataset: Path, tmp_path: Path, capsys) -> None:
    code, out, err = run(capsys, "export", dataset, "--episodes", "0,5", "--no-vlm",
                         "--state-dir", tmp_path / "state")
    assert code == 0, err
    rows = [json.loads(x) for x in out.splitlines() if x.strip()]
    assert sorted(r["key"] for r in rows) == ["episode_000000", "episode_000005"]
    code, _, err = run(capsys, "report", dataset, "--episodes", "7", "--no-vlm",
                       "--state-dir", tmp_path / "state")
    assert code == 2 and "no episode 7" in err


@pytest.mark.realdata
def test_analyze_real_dataset_prints_the_selected_episodes(real_data_dir: Path,
                                                           capsys) -> None:
    code, out, err = run(capsys, "analyze", real_data_dir, "--episodes", "1,3-4", "--json",
                         "--no-vlm")
    assert code == 0, err
    assert ids(out) == ["episode_000001", "episode_000003", "episode_000004"]


@pytest.mark.realdata
@pytest.mark.parametrize(("spec", "named"), [("0-20", "12-20"), ("3,12", "12"),
                                             ("40-", "40 or later")])
def test_analyze_real_dataset_out_of_range_exits_2(real_data_dir: Path, capsys, spec: str,
                                                   named: str) -> None:
    code, out, err = run(capsys, "analyze", real_data_dir, "--episodes", spec, "--json",
                         "--no-vlm")
    assert code == 2 and out == ""
    assert f"no episode {named} " in err and "12 episodes: 0-11" in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


@pytest.mark.realdata
def test_calibrate_real_dataset_on_a_selection(real_data_dir: Path, task_file: Path,
                                               capsys) -> None:
    code, _, err = run(capsys, "calibrate", real_data_dir, "--episodes", "0-4", "--task",
                       task_file)
    assert code == 0, err
    th = load_task(task_file).thresholds
    assert th is not None and th.n_experts == 5
    assert [e.rsplit("#", 1)[1] for e in th.experts] == [f"episode_{i:06d}"
                                                         for i in range(5)]
    assert all((task_file.parent / e.rsplit("#", 1)[0]).resolve() == real_data_dir.resolve()
               for e in th.experts)


@pytest.mark.realdata
def test_calibrate_real_dataset_out_of_range_leaves_the_task(real_data_dir: Path,
                                                             task_file: Path, capsys) -> None:
    code, _, err = run(capsys, "calibrate", real_data_dir, "--episodes", "10-12", "--task",
                       task_file)
    assert code == 2 and "no episode 12" in err and "Traceback" not in err
    assert task_file.read_text(encoding="utf-8") == TASK_TEXT
