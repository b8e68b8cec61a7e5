"""Unterminated, truncated, broken and hostile episode folders: a clear EpisodeReadError
or the frames that are there, never another exception, and never a write."""

from __future__ import annotations

import os
import random
import shutil
from pathlib import Path

import numpy as np
import pytest
from recorder_fixtures import add_frame, checksums, expected, record, write_raw

from dqaf_tui.episode import EpisodeState
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.unitree_json import (
    UnitreeLiveReader,
    is_unitree_episode,
    read_unitree_episode,
)


def _recorded_with_ends(folder: Path, n: int, **kw) -> tuple[bytes, list[int]]:
    """A complete episode and the file size right after each frame was appended."""
    w = RecorderWriter(folder, **kw)
    w.create()
    ends = []
    for i in range(n):
        add_frame(w, i, 1, cams=("color_0",))
        ends.append(w.json_path.stat().st_size)
    w.finish()
    return w.json_path.read_bytes(), ends


def _read_cut(folder: Path, raw: bytes, cut: int, **kw):
    (folder / "data.json").write_bytes(raw[:cut])
    return read_unitree_episode(folder, **kw)


def _check_cut(folder: Path, raw: bytes, cut: int, ends: list[int], full) -> int | str:
    """Read ``raw[:cut]`` as data.json: the frames complete before the cut, or an error."""
    n_complete = sum(e <= cut for e in ends)
    try:
        ep = read_unitree_episode(folder)
    except EpisodeReadError as e:
        assert n_complete == 0, (cut, e)
        assert "holds no complete frame" in str(e) or "is empty" in str(e)
        return "error"
    assert ep.n_frames == n_complete, cut
    assert ep.status is EpisodeState.ABORTED, cut
    np.testing.assert_array_equal(ep.state, full.state[:n_complete])
    np.testing.assert_array_equal(ep.command, full.command[:n_complete])
    assert not any("malformed" in w for w in ep.warnings), (cut, ep.warnings)
    assert any("unterminated" in w for w in ep.warnings)
    return n_complete


def test_unterminated_file_cut_at_every_byte(tmp_path, monkeypatch):
    folder = tmp_path / "ep"
    raw, ends = _recorded_with_ends(folder, 2)
    full = read_unitree_episode(folder)
    assert raw[ends[0]:ends[0] + 3] == b",\n{"  # the separator the recorder writes
    content = [raw]
    monkeypatch.setattr(Path, "read_bytes", lambda self: content[0])
    seen = set()
    every = range(ends[0] + 200)  # header, first frame, separator, start of the second
    for cut in [*every, *range(every.stop, len(raw), 5)]:  # data.json served from memory
        content[0] = raw[:cut]
        seen.add(_check_cut(folder, raw, cut, ends, full))
    assert seen == {"error", 1, 2}
    monkeypatch.undo()
    for cut in [*range(0, len(raw), 23), ends[0] + 1, ends[0] + 2, ends[1] + 2]:  # real files
        (folder / "data.json").write_bytes(raw[:cut])
        _check_cut(folder, raw, cut, ends, full)
    assert _read_cut(folder, raw, len(raw)).status is EpisodeState.COMPLETE


def test_unterminated_status_recording_when_asked(tmp_path):
    folder = tmp_path / "ep"
    raw, ends = _recorded_with_ends(folder, 3, ending="rewards")
    for cut in (ends[1], ends[1] + 1, ends[1] + 2, ends[2] + 4, len(raw) - 1, len(raw) - 3):
        ep = _read_cut(folder, raw, cut, unterminated=EpisodeState.RECORDING)
        assert ep.status is EpisodeState.RECORDING
        assert ep.n_frames == sum(e <= cut for e in ends)
        assert any("still recording" in w for w in ep.warnings)


def test_at_once_file_cut_while_being_written(tmp_path):
    folder = tmp_path / "ep"
    record(folder, n=3, hand_len=1, cams=(), style="at_once")
    raw = (folder / "data.json").read_bytes()
    closing, data = b"\n        }", raw.index(b'"data"')  # frames close at column 8
    ends = [i + len(closing) for i in range(data, len(raw)) if raw.startswith(closing, i)]
    assert len(ends) == 3
    full = read_unitree_episode(folder)
    counts = set()
    for cut in [*range(data, len(raw), 37), *(e + k for e in ends for k in (-1, 0, 2))]:
        n_complete = sum(e <= cut for e in ends)
        try:
            ep = _read_cut(folder, raw, cut)
        except EpisodeReadError:
            assert n_complete == 0
            continue
        assert ep.status is EpisodeState.ABORTED and ep.n_frames == n_complete, cut
        np.testing.assert_array_equal(ep.state, full.state[:n_complete])
        assert not any("malformed" in w for w in ep.warnings)
        counts.add(n_complete)
    assert counts == {1, 2, 3}


def test_missing_folder_and_missing_data_json(tmp_path):
    with pytest.raises(EpisodeReadError, match="no such episode folder"):
        read_unitree_episode(tmp_path / "nope")
    (tmp_path / "ep" / "colors").mkdir(parents=True)
    with pytest.raises(EpisodeReadError, match=r"holds no data\.json"):
        read_unitree_episode(tmp_path / "ep")
    assert not is_unitree_episode(tmp_path / "ep")
    (tmp_path / "file").write_text("x")
    with pytest.raises(EpisodeReadError, match="is not a folder"):
        read_unitree_episode(tmp_path / "file")
    with pytest.raises(EpisodeReadError, match=r"holds no data\.json"):
        UnitreeLiveReader(tmp_path / "ep")


def test_data_json_is_a_directory(tmp_path):
    (tmp_path / "ep" / "data.json").mkdir(parents=True)
    with pytest.raises(EpisodeReadError, match="is a directory"):
        read_unitree_episode(tmp_path / "ep")
    assert not is_unitree_episode(tmp_path / "ep")


def test_data_json_is_a_fifo_does_not_block(tmp_path):
    (tmp_path / "ep").mkdir()
    os.mkfifo(tmp_path / "ep" / "data.json")
    with pytest.raises(EpisodeReadError, match="not a regular file"):
        read_unitree_episode(tmp_path / "ep")


BAD_CONTENT = [
    (b"", "is empty"),
    (b" \n\t\n", "is empty"),
    (random.Random(1).randbytes(5000), "holds no complete frame"),
    (b"\xff\xfe{\x00\x80\x81" * 100, "holds no complete frame"),
    (b"[1, 2, 3]", "not a JSON object"),
    (b'{"info": {}, "data": {"idx": 0}}', "'data' is not an array"),
    (b'{"info": {}, "data": []}', "holds no complete frame"),
    (b'{"info": {}, "text": {}}', "no 'data' array"),
    (b'{"info": {"a": 1 2}, "data": [', "header value 'info' is malformed"),
    (b'{"info" 5, "data": [', "not followed by ':'"),
    (b'{"data": [' + b"[" * 100000, "holds no complete frame"),
]


@pytest.mark.parametrize(("content", "reason"), BAD_CONTENT,
                         ids=[f"bad{i}" for i in range(len(BAD_CONTENT))])
def test_bad_content_is_a_clear_error(tmp_path, content, reason):
    (tmp_path / "ep").mkdir()
    (tmp_path / "ep" / "data.json").write_bytes(content)
    with pytest.raises(EpisodeReadError, match=reason) as e:
        read_unitree_episode(tmp_path / "ep")
    assert e.value.path.name in ("data.json", "ep")


def test_header_only_file_is_a_clear_error(tmp_path):
    w = record(tmp_path / "ep", n=0, finish=False)
    assert w.json_path.read_bytes().endswith(b'"data": [\n')
    with pytest.raises(EpisodeReadError, match="holds no complete frame"):
        read_unitree_episode(tmp_path / "ep")
    w.finish()
    with pytest.raises(EpisodeReadError, match="holds no complete frame"):
        read_unitree_episode(tmp_path / "ep")


def test_invalid_utf8_in_the_text_is_replaced_and_reported(tmp_path):
    w = record(tmp_path / "ep", n=3)
    raw = w.json_path.read_bytes().replace(b"Pick up the can", b"Pick \xff\xfe the can")
    w.json_path.write_bytes(raw)
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.status is EpisodeState.COMPLETE and ep.n_frames == 3
    assert ep.task_text == "Pick \ufffd\ufffd the can on the table."
    assert "data.json holds invalid UTF-8 bytes (replaced by U+FFFD)" in ep.warnings
    np.testing.assert_array_equal(ep.state, expected([0, 1, 2], 6)[0])


def test_garbage_after_the_data_array(tmp_path):
    w = record(tmp_path / "ep", n=3, finish=False)
    write_raw(w, "\n]\nGARBAGE")
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.n_frames == 3 and ep.status is EpisodeState.ABORTED
    assert any("unexpected character 'G'" in x for x in ep.warnings)


def test_garbage_frame_at_the_end_of_an_unterminated_file(tmp_path):
    w = record(tmp_path / "ep", n=3, finish=False)
    write_raw(w, ",\n{\n    \"idx\": 3, oops\n}")
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.n_frames == 3 and ep.status is EpisodeState.ABORTED
    assert any("malformed frame after the frame with idx 2" in x for x in ep.warnings)


def test_nul_bytes_left_by_a_crash_after_the_last_frame(tmp_path):
    w = record(tmp_path / "ep", n=3, finish=False)
    with open(w.json_path, "ab") as f:
        f.write(b"\x00" * 4096)  # size updated, data never written (no fsync)
    ep = read_unitree_episode(tmp_path / "ep")
    assert ep.n_frames == 3 and ep.status is EpisodeState.ABORTED
    np.testing.assert_array_equal(ep.state, expected([0, 1, 2], 6)[0])


def test_symlink_loops(tmp_path):
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    with pytest.raises(EpisodeReadError, match="cannot be opened"):
        read_unitree_episode(tmp_path / "loop")
    assert not is_unitree_episode(tmp_path / "loop")
    (tmp_path / "ep").mkdir()
    (tmp_path / "ep" / "data.json").symlink_to(tmp_path / "ep" / "data.json")
    with pytest.raises(EpisodeReadError, match="cannot be opened"):
        read_unitree_episode(tmp_path / "ep")
    with pytest.raises(EpisodeReadError, match="cannot be opened"):
        UnitreeLiveReader(tmp_path / "ep")
    record(tmp_path / "ep2", n=3)
    shutil.rmtree(tmp_path / "ep2" / "colors")
    (tmp_path / "ep2" / "colors").symlink_to(tmp_path / "ep2" / "colors")
    (tmp_path / "ep2" / "self").symlink_to(tmp_path / "ep2")
    ep = read_unitree_episode(tmp_path / "ep2")
    assert ep.n_frames == 3 and ep.frames == {}
    assert "camera color_0: 3 referenced images are missing" in ep.warnings


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads files whatever their mode; "
                    "test_read_error_is_reported covers the error path")
def test_unreadable_file(tmp_path):
    record(tmp_path / "ep", n=2)
    (tmp_path / "ep" / "data.json").chmod(0)
    try:
        with pytest.raises(EpisodeReadError, match="cannot be read"):
            read_unitree_episode(tmp_path / "ep")
        with pytest.raises(EpisodeReadError, match="cannot be read"):
            UnitreeLiveReader(tmp_path / "ep").poll()
    finally:
        (tmp_path / "ep" / "data.json").chmod(0o644)


def test_read_error_is_reported(tmp_path, monkeypatch):
    record(tmp_path / "ep", n=2)

    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    live = UnitreeLiveReader(tmp_path / "ep")
    monkeypatch.setattr(Path, "read_bytes", denied)
    monkeypatch.setattr("builtins.open", denied)
    with pytest.raises(EpisodeReadError, match="cannot be read \\(Permission denied\\)"):
        read_unitree_episode(tmp_path / "ep")
    with pytest.raises(EpisodeReadError, match="cannot be read \\(Permission denied\\)"):
        live.poll()


def test_reader_never_writes(tmp_path):
    folder = tmp_path / "ep"
    w = record(folder, n=4, finish=False)
    write_raw(w, ',\n{"idx": 4, "broken": }')
    (folder / "colors" / "000002_color_1.jpg").unlink()
    os.utime(folder / "data.json", ns=(1_000_000_000, 1_000_000_000))
    before = checksums(folder)
    listing = sorted(os.listdir(folder)), sorted(os.listdir(folder / "colors"))
    ep = read_unitree_episode(folder)
    live = UnitreeLiveReader(folder)
    live.poll()
    live.episode()
    ep.frames["color_0"].read(0)
    assert checksums(folder) == before
    assert (sorted(os.listdir(folder)), sorted(os.listdir(folder / "colors"))) == listing
    assert ep.n_frames == 4


@pytest.mark.parametrize("fps", ["1e5", "1e9", "1e-300", "0.5"])
def test_an_absurd_recorder_fps_is_replaced_not_used(tmp_path, fps):
    """The header names an absurd rate (a corrupt file): the reader warns and assumes
    30 Hz instead of sizing filters by it (1e5 Hz used to ask the smoothing filter for
    a 400 000-sample window: a minute, then a MemoryError)."""
    from dqaf_tui.analysis.pipeline import assess
    from dqaf_tui.task import Task

    folder = tmp_path / "episode_0001"
    record(folder, n=90, cams=(), fps=30.0)
    raw = (folder / "data.json").read_text()
    assert raw.count('"fps": 30.0') == 2          # the image and depth blocks
    (folder / "data.json").write_text(raw.replace('"fps": 30.0', f'"fps": {fps}'))
    ep = read_unitree_episode(folder)
    assert ep.fps == 30.0 and ep.duration == pytest.approx(90 / 30.0)
    assert any("implausible" in w for w in ep.warnings)
    a = assess(ep, Task(name="t"))
    assert a.episode.fps == 30.0 and a.episode.duration_s == pytest.approx(90 / 30.0)
