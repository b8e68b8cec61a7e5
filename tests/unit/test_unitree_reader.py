"""Reading complete xr_teleoperate episodes in every layout the recorder has written."""

from __future__ import annotations

import json
import math

import numpy as np
import orjson
import pytest
from recorder_fixtures import CAMS4, add_frame, expected, item, raw_frame, record, write_raw

from dqaf_tui.episode import EpisodeState, SourceFormat
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.frames import JpegFrames
from dqaf_tui.sources.unitree_json import is_unitree_episode, read_unitree_episode

INSPIRE_NOTE = "Inspire assumed"


def _only_expected_warnings(warnings: list[str]) -> list[str]:
    return [w for w in warnings if INSPIRE_NOTE not in w]


@pytest.mark.parametrize("ending", ["plain", "rewards"])
def test_incremental_complete_both_endings(tmp_path, ending):
    w = record(tmp_path / "ep", n=6, ending=ending)
    raw = w.json_path.read_bytes()
    tail = b"\n]\n}" if ending == "plain" else b'\n],\n"rewards": {\n    "success": true\n}\n}'
    assert raw.endswith(tail)
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected(list(range(6)), 6)
    assert ep.status is EpisodeState.COMPLETE
    assert ep.source_format is SourceFormat.UNITREE_JSON
    assert ep.robot.name == "g1_inspire" and ep.state.shape == (6, 26)
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    np.testing.assert_allclose(ep.t, np.arange(6) / 30.0)
    assert ep.task_text == "Pick up the can on the table."
    assert sorted(ep.frames) == list(CAMS4)
    assert all(len(ep.frames[c].times()) == 6 for c in CAMS4)
    assert ep.frames["color_2"].paths[4].name == "000004_color_2.jpg"
    assert _only_expected_warnings(ep.warnings) == []
    assert any(INSPIRE_NOTE in x for x in ep.warnings)
    assert is_unitree_episode(tmp_path / "ep") and is_unitree_episode(str(tmp_path / "ep"))


def test_at_once_file(tmp_path):
    w = record(tmp_path / "ep", n=5, style="at_once", hand_len=7)
    assert b'\n        {\n            "idx": 0' in w.json_path.read_bytes()  # nested layout
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected(list(range(5)), 7)
    assert ep.status is EpisodeState.COMPLETE and ep.robot.name == "g1_dex3"
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)


def test_at_once_with_nan_literals(tmp_path):
    w = RecorderWriter(tmp_path / "ep", style="at_once")
    w.create()
    for i in range(4):
        add_frame(w, i, 6)
    w._items[2]["states"]["left_arm"]["qpos"][0] = float("nan")
    w.finish()
    with pytest.raises(orjson.JSONDecodeError):
        orjson.loads(w.json_path.read_bytes())
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.status is EpisodeState.COMPLETE and ep.n_frames == 4
    assert np.isnan(ep.state[2, 0]) and np.isfinite(ep.state[[0, 1, 3]]).all()
    assert "1 frames with NaN or infinite values in states.left_arm.qpos" in ep.warnings


def test_avp_era_keys_and_null_body(tmp_path):
    w = record(tmp_path / "ep", n=4, keys="avp")
    doc = json.loads(w.json_path.read_text())
    assert "left_hand" in doc["data"][0]["states"] and doc["data"][0]["states"]["body"] is None
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected(list(range(4)), 6)
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    assert _only_expected_warnings(ep.warnings) == []


def test_avp_malformed_hand_is_named_by_its_key(tmp_path):
    w = RecorderWriter(tmp_path / "ep", keys="avp")
    w.create()
    for i in range(4):
        it = item(i, keys="avp")
        if i == 1:
            it["actions"]["right_hand"]["qpos"] = [0.5]
        add_frame(w, i, 6, override=it)
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    assert "1 frames with a missing or malformed actions.right_hand.qpos (values set to NaN)" \
        in ep.warnings
    assert np.isnan(ep.command[1, 20:26]).all() and np.isfinite(ep.command[1, :20]).all()


def test_60hz_rate_from_info(tmp_path):
    record(tmp_path / "ep", n=5, fps=60.0)
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.fps == 60.0
    np.testing.assert_allclose(ep.t, np.arange(5) / 60.0)
    assert math.isclose(ep.duration, 5 / 60.0)


@pytest.mark.parametrize(("hand_len", "hint", "name", "dim"), [
    (7, None, "g1_dex3", 28),
    (6, None, "g1_inspire", 26),
    (6, "g1_brainco", "g1_brainco", 26),
    (6, "g1_inspire", "g1_inspire", 26),
    (1, None, "g1_dex1", 16),
    (0, None, "g1_nohand", 14),
])
def test_hand_types(tmp_path, hand_len, hint, name, dim):
    record(tmp_path / "ep", n=3, hand_len=hand_len)
    ep = read_unitree_episode(tmp_path / "ep", robot=hint)
    st, cm = expected([0, 1, 2], hand_len)
    assert ep.robot.name == name and ep.state.shape == (3, dim)
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    assert any(INSPIRE_NOTE in x for x in ep.warnings) == (hand_len == 6 and hint is None)
    assert len(ep.hands()) == (0 if hand_len == 0 else 2)


def test_hint_that_contradicts_the_recording_is_a_clear_error(tmp_path):
    record(tmp_path / "ep", n=3, hand_len=7)
    with pytest.raises(EpisodeReadError, match=r"g1_brainco.*expects 6.*has 7") as e:
        read_unitree_episode(tmp_path / "ep", robot="g1_brainco")
    assert e.value.path == tmp_path / "ep" / "data.json"
    with pytest.raises(EpisodeReadError, match="unknown robot profile"):
        read_unitree_episode(tmp_path / "ep", robot="g1_nonsense")


def test_dropped_frames_leave_gaps_in_time(tmp_path):
    idxs = [0, 1, 2, 5, 6, 10]
    record(tmp_path / "ep", idxs=idxs)
    ep = read_unitree_episode(tmp_path / "ep")
    np.testing.assert_allclose(ep.t, np.array(idxs) / 30.0)
    np.testing.assert_array_equal(ep.state, expected(idxs, 6)[0])
    assert "dropped frames: 5 missing idx values in 2 gaps (time kept as idx / fps)" \
        in ep.warnings
    assert ep.frames["color_0"].times().tolist() == ep.t.tolist()


def test_duplicate_and_decreasing_idx_are_dropped(tmp_path):
    record(tmp_path / "ep", idxs=[0, 1, 1, 2, 1, 3])
    ep = read_unitree_episode(tmp_path / "ep")
    np.testing.assert_allclose(ep.t, np.arange(4) / 30.0)
    np.testing.assert_array_equal(ep.state, expected([0, 1, 2, 3], 6)[0])
    assert "2 frames with a repeated or decreasing idx ignored" in ep.warnings
    assert not any("dropped frames" in x for x in ep.warnings)


def test_first_idx_not_zero(tmp_path):
    record(tmp_path / "ep", idxs=[3, 4, 5])
    ep = read_unitree_episode(tmp_path / "ep")
    np.testing.assert_allclose(ep.t, np.arange(3) / 30.0)
    assert ep.meta["idx0"] == 3 and "first frame has idx 3, not 0" in ep.warnings


def test_missing_camera_files_are_reported_and_skipped(tmp_path):
    record(tmp_path / "ep", n=6)
    for i in (1, 4):
        (tmp_path / "ep" / "colors" / f"00000{i}_color_1.jpg").unlink()
    ep = read_unitree_episode(tmp_path / "ep")
    assert "camera color_1: 2 referenced images are missing" in ep.warnings
    np.testing.assert_allclose(ep.frames["color_1"].times(), np.array([0, 2, 3, 5]) / 30.0)
    assert len(ep.frames["color_0"]) == 6
    assert all(p.exists() for p in ep.frames["color_1"].paths)
    assert ep.frames["color_1"].read(1).shape == (8, 8, 3)


def test_camera_off_for_some_frames(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    for i in range(6):
        add_frame(w, i, 6, cams=CAMS4 if i not in (2, 3) else CAMS4[:2])
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    np.testing.assert_allclose(ep.frames["color_3"].times(), np.array([0, 1, 4, 5]) / 30.0)
    assert len(ep.frames["color_0"]) == 6
    assert not any("missing" in x for x in ep.warnings)


def test_no_camera_at_all(tmp_path):
    record(tmp_path / "ep", n=3, cams=())
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.frames == {} and "no camera images recorded" in ep.warnings


def _set(path: str, value):
    def change(it):
        node = it
        keys = path.split(".")
        for k in keys[:-1]:
            node = node[k]
        if value is KeyError:
            del node[keys[-1]]
        else:
            node[keys[-1]] = value
    return change


# (change to frame 2, field named in the warning, columns that become NaN in state/command)
MALFORMED = [
    (_set("states", KeyError), "states", ("state", slice(0, 26))),
    (_set("states", None), "states", ("state", slice(0, 26))),
    (_set("states.left_arm", KeyError), "states.left_arm.qpos", ("state", slice(0, 7))),
    (_set("states.left_arm.qpos", KeyError), "states.left_arm.qpos", ("state", slice(0, 7))),
    (_set("states.right_arm.qpos", [0.1] * 6), "states.right_arm.qpos", ("state", slice(7, 14))),
    (_set("actions.left_arm.qpos", ["0.5"] * 7), "actions.left_arm.qpos",
     ("command", slice(0, 7))),
    (_set("actions.left_ee.qpos", None), "actions.left_ee.qpos", ("command", slice(14, 20))),
    (_set("actions.right_ee.qpos", [0.1, None, 0.1, 0.1, 0.1, 0.1]), "actions.right_ee.qpos",
     ("command", slice(20, 26))),
    (_set("states.left_ee.qpos", [True] * 6), "states.left_ee.qpos", ("state", slice(14, 20))),
    (_set("states.right_ee.qpos", [[0.1]] * 6), "states.right_ee.qpos",
     ("state", slice(20, 26))),
    (_set("states.right_ee", [0.1] * 6), "states.right_ee.qpos", ("state", slice(20, 26))),
    (_set("actions.right_arm.qpos", {"a": 1}), "actions.right_arm.qpos",
     ("command", slice(7, 14))),
]


@pytest.mark.parametrize(("change", "field", "nan"), MALFORMED)
def test_malformed_field_gives_nan_and_a_warning(tmp_path, change, field, nan):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    for i in range(5):
        it = item(i, cams=CAMS4)
        if i == 2:
            change(it)
        add_frame(w, i, 6, override=it)
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected(list(range(5)), 6)
    want = {"state": st, "command": cm}
    kind, cols = nan
    want[kind][2, cols] = np.nan
    np.testing.assert_array_equal(ep.state, want["state"])
    np.testing.assert_array_equal(ep.command, want["command"])
    assert f"1 frames with a missing or malformed {field} (values set to NaN)" in ep.warnings
    assert len(_only_expected_warnings(ep.warnings)) == 1, ep.warnings


def test_missing_idx_is_numbered_in_sequence(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    for i in range(4):
        it = item(i)
        if i == 2:
            it["idx"] = "2"
        add_frame(w, i, 6, override=it)
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    np.testing.assert_allclose(ep.t, np.arange(4) / 30.0)
    np.testing.assert_array_equal(ep.state, expected([0, 1, 2, 3], 6)[0])
    assert "1 frames with a missing or malformed idx (numbered in sequence)" in ep.warnings


@pytest.mark.parametrize("entry", [5, "frame", None, [1, 2], True])
def test_data_entry_that_is_not_an_object(tmp_path, entry):
    w = record(tmp_path / "ep", n=2, finish=False)
    write_raw(w, ",\n" + raw_frame(entry))
    for i in (2, 3):
        add_frame(w, i, 6)
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.status is EpisodeState.COMPLETE
    np.testing.assert_array_equal(ep.state, expected([0, 1, 2, 3], 6)[0])
    assert "1 data entries are not frame objects; skipped" in ep.warnings


def test_nan_and_infinity_literals(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    for i in range(5):
        it = item(i, cams=CAMS4)
        if i == 1:
            it["states"]["left_arm"]["qpos"][3] = float("nan")
        if i == 3:
            it["actions"]["right_ee"]["qpos"][0] = float("inf")
            it["actions"]["right_ee"]["qpos"][1] = float("-inf")
        add_frame(w, i, 6, override=it)
    w.finish()
    raw = w.json_path.read_bytes()
    assert b"NaN" in raw and b"-Infinity" in raw
    with pytest.raises(orjson.JSONDecodeError):
        orjson.loads(raw)
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.status is EpisodeState.COMPLETE and ep.n_frames == 5
    st, cm = expected(list(range(5)), 6)
    st[1, 3] = np.nan
    cm[3, 20:22] = [np.inf, -np.inf]
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    assert "1 frames with NaN or infinite values in states.left_arm.qpos" in ep.warnings
    assert "1 frames with NaN or infinite values in actions.right_ee.qpos" in ep.warnings
    assert sorted(ep.frames) == list(CAMS4)


def test_numbers_beyond_float_range(tmp_path):
    w = record(tmp_path / "ep", n=2, finish=False, cams=())
    big = raw_frame(item(2)).replace('"idx": 2,', '"idx": 2, "x": 1e400,', 1)
    write_raw(w, ",\n" + big.replace("0.002", "1" + "0" * 400, 1))  # states.left_arm
    add_frame(w, 3, 6, cams=())
    write_raw(w, ",\n" + raw_frame(item(4)).replace("0.504", "-1e999", 1))  # actions.left_arm
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected([0, 1, 2, 3, 4], 6)
    st[2, 0:7] = np.nan
    cm[4, 0] = -np.inf
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    assert "1 frames with a missing or malformed states.left_arm.qpos (values set to NaN)" \
        in ep.warnings
    assert "1 frames with NaN or infinite values in actions.left_arm.qpos" in ep.warnings


def test_unknown_keys_are_ignored(tmp_path):
    w = RecorderWriter(tmp_path / "ep", ending="rewards")
    w.create()
    for i in range(4):
        it = item(i, cams=CAMS4)
        it["carpet_tactiles"] = {"left": [[1, 2], [3, 4]]}
        it["states"]["waist"] = {"qpos": [0.1, 0.2, 0.3]}
        it["states"]["left_arm"]["extra"] = "x"
        it["actions"]["body"] = {"qpos": [0.1, 0.0, 0.2]}
        it["colors"]["color_9"] = 17  # not a path: ignored
        add_frame(w, i, 6, override=it)
    w.finish()
    ep = read_unitree_episode(tmp_path / "ep")
    st, cm = expected(list(range(4)), 6)
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    assert _only_expected_warnings(ep.warnings) == []
    assert sorted(ep.frames) == list(CAMS4)


def test_non_ascii_text_and_fps_fallback(tmp_path):
    folder = tmp_path / "pick cube" / "episode_0001"
    goal = "拿起桌上的罐子 — café"
    w = record(folder, n=3, text={"goal": goal, "desc": "d", "steps": "s"})
    raw = w.json_path.read_text(encoding="utf-8")
    w.json_path.write_text(raw.replace('"fps": 30.0', '"fps": "fast"'), encoding="utf-8")
    ep = read_unitree_episode(folder)
    assert ep.task_text == goal and ep.id == "episode_0001"
    assert ep.fps == 30.0 and any("info.image.fps missing, invalid or implausible" in x
                                for x in ep.warnings)
    assert ep.meta["version"] == "1.0.0" and ep.meta["text"]["goal"] == goal


def test_jpeg_frames_forms_and_failures(tmp_path):
    record(tmp_path / "ep", n=3, cams=("color_0",))
    colors = tmp_path / "ep" / "colors"
    names = [f"00000{i}_color_0.jpg" for i in range(3)]
    by_name = JpegFrames("color_0", np.arange(3) / 30, directory=colors, names=names)
    by_path = JpegFrames("color_0", np.arange(3) / 30, [colors / n for n in names])
    assert by_name.paths == by_path.paths and len(by_name) == 3
    assert by_name.read(2, max_side=4).shape == (4, 4, 3)
    assert by_name.read(3) is None and by_name.read(-1) is None
    (colors / names[1]).write_bytes(b"not a jpeg")
    assert by_path.read(1) is None
    (colors / names[0]).unlink()
    assert by_path.read(0) is None
    assert by_name.nearest(0.04) == 1 and by_name.nearest(9.0) == 2
    with pytest.raises(ValueError, match="2 files for 3 times"):
        JpegFrames("c", np.arange(3), directory=colors, names=names[:2])
    with pytest.raises(ValueError, match="needs paths"):
        JpegFrames("c", np.arange(3))
