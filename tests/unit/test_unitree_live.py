"""UnitreeLiveReader on a data.json that grows as the recorder writes it."""

from __future__ import annotations

import json

import numpy as np
import pytest
from recorder_fixtures import add_frame, expected, item, raw_frame, record, write_raw

from dqaf_tui.episode import EpisodeState
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.unitree_json import UnitreeLiveReader, read_unitree_episode

GOAL = "拿起桌上的罐子 — café ☕"


def _same(a, b) -> None:
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_array_equal(a.command, b.command)
    assert a.robot == b.robot and a.task_text == b.task_text and a.fps == b.fps
    assert sorted(a.frames) == sorted(b.frames)
    for cam in a.frames:
        np.testing.assert_array_equal(a.frames[cam].times(), b.frames[cam].times())
        assert a.frames[cam].paths == b.frames[cam].paths


@pytest.mark.parametrize("ending", ["plain", "rewards"])
def test_frame_by_frame_growth_matches_the_full_read(tmp_path, ending):
    w = RecorderWriter(tmp_path / "ep", ending=ending, fps=60.0)
    w.create()
    live = UnitreeLiveReader(tmp_path / "ep")
    assert live.poll() == 0 and live.n_frames == 0 and not live.terminated
    with pytest.raises(EpisodeReadError, match="holds no complete frame"):
        live.episode()
    for i in range(8):
        add_frame(w, i, 7)
        assert live.poll() == 1 and live.n_frames == i + 1
        size = w.json_path.stat().st_size
        assert live.tail.bytes_read == size and live.tail.pending_chars == 0
        if i == 3:
            mid = live.episode()
            assert mid.status is EpisodeState.RECORDING and mid.n_frames == 4
    w.finish()
    assert live.poll() == 0 and live.terminated
    ep = live.episode()
    full = read_unitree_episode(tmp_path / "ep")
    assert ep.status is EpisodeState.COMPLETE and full.status is EpisodeState.COMPLETE
    _same(ep, full)
    assert ep.warnings == full.warnings
    assert live.poll() == 0  # a terminated file is not read again


def _grow_in_pieces(tmp_path, raw: bytes, cuts: list[int]) -> UnitreeLiveReader:
    """Write ``raw`` to a fresh data.json in pieces ending at ``cuts``, polling after each."""
    folder = tmp_path / "grow"
    (folder / "colors").mkdir(parents=True)
    path = folder / "data.json"
    path.write_bytes(b"")
    live = UnitreeLiveReader(folder)
    done = 0
    for cut in [*cuts, len(raw)]:
        if cut <= done:
            continue
        with open(path, "ab") as f:
            f.write(raw[done:cut])
        done = cut
        live.poll()
        # never more than one partial frame is held, however the bytes arrive
        assert live.tail.pending_chars < 4000
    return live


def test_polls_mid_frame_and_mid_utf8_character(tmp_path):
    src = tmp_path / "src"
    record(src, n=6, hand_len=6, cams=(), text={"goal": GOAL, "desc": "é", "steps": "ü"})
    raw = (src / "data.json").read_bytes()
    start = raw.index(GOAL.encode())
    multibyte = [start + k for k in range(len(GOAL.encode())) if raw[start + k] >= 0x80]
    cuts = sorted({*range(0, start + 80), *multibyte, *range(start, len(raw), 37)})
    live = _grow_in_pieces(tmp_path, raw, cuts)
    assert live.terminated and live.n_frames == 6
    ep = live.episode()
    assert ep.task_text == GOAL and ep.meta["text"]["desc"] == "é"
    assert not any("UTF-8" in w for w in ep.warnings)
    full = read_unitree_episode(src)
    np.testing.assert_array_equal(ep.state, full.state)
    np.testing.assert_array_equal(ep.command, full.command)
    np.testing.assert_array_equal(ep.t, full.t)


def test_byte_by_byte_growth_of_a_nan_file(tmp_path):
    src = tmp_path / "src"
    w = RecorderWriter(src, text={"goal": GOAL, "desc": "", "steps": ""})
    w.create()
    for i in range(2):
        it = item(i)
        it["states"]["right_ee"]["qpos"][2] = float("nan") if i == 1 else 0.5
        add_frame(w, i, 6, cams=(), override=it)
    w.finish()
    raw = w.json_path.read_bytes()
    live = _grow_in_pieces(tmp_path, raw, list(range(len(raw))))
    ep = live.episode()
    assert ep.status is EpisodeState.COMPLETE and ep.n_frames == 2 and ep.task_text == GOAL
    full = read_unitree_episode(src)
    np.testing.assert_array_equal(ep.state, full.state)
    assert np.isnan(ep.state[1, 22]) and ep.state[0, 22] == 0.5


def test_malformed_frame_in_a_growing_file_is_skipped(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    live = UnitreeLiveReader(tmp_path / "ep")
    for i in range(3):
        add_frame(w, i, 6)
        live.poll()
    write_raw(w, ',\n{\n    "idx": 3,\n    "colors": {oops},\n    "states": {}\n')
    assert live.poll() == 0
    assert any("malformed frame after the frame with idx 2" in p for p in live.tail.problems)
    write_raw(w, "}")
    for i in (4, 5, 6):
        add_frame(w, i, 6)
        assert live.poll() == 1
    write_raw(w, ",\n" + raw_frame([1, 2]))
    add_frame(w, 7, 6)
    assert live.poll() == 1
    w.finish()
    live.poll()
    ep = live.episode()
    idxs = [0, 1, 2, 4, 5, 6, 7]
    st, cm = expected(idxs, 6)
    np.testing.assert_array_equal(ep.state, st)
    np.testing.assert_array_equal(ep.command, cm)
    np.testing.assert_allclose(ep.t, np.array(idxs) / 30.0)
    assert ep.status is EpisodeState.COMPLETE
    assert any(w.startswith("malformed frame after the frame with idx 2 (") for w in ep.warnings)
    assert any("after the frame with idx 6 is a list, not a frame object" in w
               for w in ep.warnings)
    assert any("dropped frames: 1 missing idx values" in w for w in ep.warnings)
    full = read_unitree_episode(tmp_path / "ep")
    _same(ep, full)
    assert ep.warnings == full.warnings


def test_robot_waits_for_a_consistent_frame(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    live = UnitreeLiveReader(tmp_path / "ep", robot="g1_brainco")
    bad = item(0)  # three of its four hand vectors have a Dex3 length
    for kind, side in (("states", "left_ee"), ("states", "right_ee"), ("actions", "left_ee")):
        bad[kind][side]["qpos"] = [0.1] * 7
    add_frame(w, 0, 6, override=bad)
    assert live.poll() == 0 and live.rows.robot is None
    add_frame(w, 1, 6)
    assert live.poll() == 2 and live.rows.robot.name == "g1_brainco"
    for i in range(2, 5):
        add_frame(w, i, 6)
    live.poll()
    ep = live.episode()
    assert ep.state.shape == (5, 26) and np.isnan(ep.state[0, 14:]).all()
    assert np.isfinite(ep.state[1:]).all() and np.isfinite(ep.command[1:]).all()
    for field in ("states.left_ee", "states.right_ee", "actions.left_ee"):
        assert f"1 frames with a missing or malformed {field}.qpos (values set to NaN)" \
            in ep.warnings
    assert not any("Inspire assumed" in x for x in ep.warnings)


def test_a_snapshot_before_the_robot_is_known(tmp_path):
    w = RecorderWriter(tmp_path / "ep")
    w.create()
    live = UnitreeLiveReader(tmp_path / "ep")
    odd = item(0, hand_len=1)
    odd["states"]["left_ee"]["qpos"] = [0.1] * 6
    add_frame(w, 0, 1, override=odd)
    assert live.poll() == 0
    ep = live.episode()  # decides from what it has
    assert ep.n_frames == 1 and ep.robot.name == "g1_dex1"
    add_frame(w, 1, 1)
    assert live.poll() == 1 and live.episode().n_frames == 2


def test_file_that_shrinks_stops_reading(tmp_path):
    w = record(tmp_path / "ep", n=4, finish=False)
    live = UnitreeLiveReader(tmp_path / "ep")
    assert live.poll() == 4
    w.json_path.write_text(json.dumps({"info": {}, "data": []}))
    assert live.poll() == 0
    ep = live.episode()
    assert ep.n_frames == 4 and ep.status is EpisodeState.RECORDING
    assert any("became shorter" in x for x in ep.warnings)
    assert live.tail.broken


def test_poll_reads_only_the_new_bytes(tmp_path, monkeypatch):
    w = record(tmp_path / "ep", n=40, finish=False, cams=())
    live = UnitreeLiveReader(tmp_path / "ep")
    assert live.poll() == 40
    reads: list[int] = []
    real_open = open

    class Spy:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def __getattr__(self, name):
            return getattr(self.f, name)

        def read(self, *args):
            data = self.f.read(*args)
            reads.append(len(data))
            return data

    monkeypatch.setattr("builtins.open", lambda *a, **k: Spy(real_open(*a, **k)))
    before = w.json_path.stat().st_size
    add_frame(w, 40, 6, cams=())
    assert live.poll() == 1
    monkeypatch.undo()
    assert reads == [w.json_path.stat().st_size - before]

