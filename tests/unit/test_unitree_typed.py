"""The typed decoder of well-formed recordings gives exactly what the general reader gives,
and declines every file that is not the common case."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from recorder_fixtures import item, raw_frame, record, write_raw

from dqaf_tui.episode import Episode
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources import unitree_json
from dqaf_tui.sources.unitree_json import read_unitree_episode
from dqaf_tui.sources.unitree_typed import decode_typed


def _general(folder: Path, robot: str | None, monkeypatch: pytest.MonkeyPatch) -> Episode:
    """The episode as the general reader alone reads it."""
    with monkeypatch.context() as m:
        m.setattr(unitree_json, "decode_typed", lambda raw, hint=None: None)
        return read_unitree_episode(folder, robot=robot)


def _assert_same(a: Episode, b: Episode) -> None:
    assert a.robot.name == b.robot.name and a.status is b.status and a.fps == b.fps
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.command, b.command)
    np.testing.assert_array_equal(a.t, b.t)
    assert a.warnings == b.warnings
    assert a.task_text == b.task_text and a.meta == b.meta
    assert sorted(a.frames) == sorted(b.frames)
    for cam in a.frames:
        assert a.frames[cam].paths == b.frames[cam].paths
        np.testing.assert_array_equal(a.frames[cam].times(), b.frames[cam].times())


@pytest.mark.parametrize(("hand_len", "robot"), [(6, None), (6, "g1_brainco"), (7, None),
                                                 (1, None), (0, None)])
@pytest.mark.parametrize("style", ["incremental", "at_once"])
def test_well_formed_recordings_decode_typed_and_match_the_general_reader(
        tmp_path, monkeypatch, hand_len, robot, style):
    folder = tmp_path / "ep"
    w = record(folder, n=8, hand_len=hand_len, idxs=[0, 1, 2, 5, 6, 7, 9, 10], style=style,
               cams=("color_0", "color_1"))
    (folder / "colors" / "000005_color_1.jpg").unlink()  # a referenced image is missing
    raw = w.json_path.read_bytes()
    cols = decode_typed(raw, robot)
    assert cols is not None, "the common case must take the typed path"
    assert cols.state.shape == (8, 14 + 2 * hand_len)
    typed, general = read_unitree_episode(folder, robot=robot), _general(folder, robot, monkeypatch)
    _assert_same(typed, general)
    assert any("dropped frames" in x for x in typed.warnings)
    assert any("missing" in x for x in typed.warnings)


def _altered(folder: Path, change: str) -> bytes:
    """A 4-frame recording with one frame (idx 2) altered as ``change`` says."""
    w = RecorderWriter(folder)
    w.create()
    for i in range(4):
        fr = item(i, cams=())
        if i == 2:
            s = fr["states"]
            if change == "bool":
                s["left_arm"]["qpos"][3] = True
            elif change == "string":
                s["right_ee"]["qpos"][0] = "0.5"
            elif change == "null_part":
                s["left_ee"] = None
            elif change == "missing_part":
                del s["right_arm"]
            elif change == "no_qpos":
                del s["left_arm"]["qpos"]
            elif change == "short_arm":
                s["left_arm"]["qpos"].pop()
            elif change == "long_hand":
                s["left_ee"]["qpos"].append(0.1)
            elif change == "repeated_idx":
                fr["idx"] = 1
            elif change == "no_idx":
                del fr["idx"]
            elif change == "no_actions":
                del fr["actions"]
            elif change == "color_not_string":
                fr["colors"] = {"color_0": 3}
            elif change == "huge":
                s["left_arm"]["qpos"][0] = 1e999
        text = raw_frame(fr)
        if change == "nan" and i == 2:
            text = text.replace("0.002", "NaN", 1)
        write_raw(w, (",\n" if i else "") + text)
    w.finish()
    return w.json_path.read_bytes()


@pytest.mark.parametrize("change", ["bool", "string", "null_part", "missing_part", "no_qpos",
                                    "short_arm", "long_hand", "repeated_idx", "no_idx",
                                    "no_actions", "color_not_string", "huge", "nan"])
def test_anything_unusual_goes_to_the_general_reader(tmp_path, monkeypatch, change):
    raw = _altered(tmp_path / "ep", change)
    assert decode_typed(raw) is None
    _assert_same(read_unitree_episode(tmp_path / "ep"), _general(tmp_path / "ep", None,
                                                                   monkeypatch))


def test_declines_files_it_cannot_decode_whole(tmp_path):
    w = record(tmp_path / "open", n=3, finish=False, cams=())
    assert decode_typed(w.json_path.read_bytes()) is None          # unterminated
    avp = record(tmp_path / "avp", n=3, keys="avp", cams=())
    assert decode_typed(avp.json_path.read_bytes()) is None        # pre-v1.3 key names
    assert decode_typed(b'{"info": {}, "data": []}') is None        # no frame
    assert decode_typed(b'{"data": [1, 2]}') is None                # frames not objects
    ok = record(tmp_path / "ok", n=3, cams=())
    assert decode_typed(ok.json_path.read_bytes(), "g1_dex3") is None  # hint disagrees


_values = st.one_of(st.floats(-1e6, 1e6, allow_nan=False), st.integers(-1000, 1000))


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_random_well_formed_values_read_the_same_both_ways(tmp_path_factory, data):
    hand_len = data.draw(st.sampled_from([0, 1, 6, 7]))
    n = data.draw(st.integers(1, 12))
    steps = data.draw(st.lists(st.integers(1, 4), min_size=n, max_size=n))
    idxs = np.cumsum(steps).tolist()
    folder = tmp_path_factory.mktemp("ep") / "ep"
    w = RecorderWriter(folder)
    w.create()
    for k, i in enumerate(idxs):
        fr = item(i, hand_len, cams=())
        for kind in ("states", "actions"):
            for vec in fr[kind].values():
                if vec and vec.get("qpos"):
                    vec["qpos"] = data.draw(st.lists(_values, min_size=len(vec["qpos"]),
                                                     max_size=len(vec["qpos"])))
        write_raw(w, (",\n" if k else "") + json.dumps(fr, indent=4))
    w.finish()
    cols = decode_typed(w.json_path.read_bytes())
    assert cols is not None
    with pytest.MonkeyPatch.context() as mp:
        _assert_same(read_unitree_episode(folder), _general(folder, None, mp))
