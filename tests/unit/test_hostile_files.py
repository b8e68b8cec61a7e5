"""Readers and discovery against hostile trees, on real files: folder names that are not
UTF-8, symbolic links out of the folder given, file content that must not be echoed,
huge or endless data.json files, takes still being recorded."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fixtures_writers import synthetic_episode, write_xr_episode
from recorder_fixtures import record, write_raw

from dqaf_tui.episode import EpisodeState
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.detect import discover
from dqaf_tui.sources.json_tail import MAX_PENDING_CHARS, DataJsonTail
from dqaf_tui.sources.unitree_json import UnitreeLiveReader, read_unitree_episode
from dqaf_tui.watch.discovery import episode_dir_of, scan

BAD = os.fsdecode(b"ep\xff")
SECRET = "root:x:0:0:the-secret-line:/root:/bin/bash\n"


def xr(folder: Path, n: int = 8) -> Path:
    return write_xr_episode(folder, synthetic_episode(n=n, seed=1))


# ---- names that are not UTF-8 -------------------------------------------------------
def test_a_folder_name_that_is_not_utf8_is_one_named_error(tmp_path: Path) -> None:
    xr(tmp_path / "episode_1")
    xr(tmp_path / BAD)
    xr(tmp_path / "episode_2")
    (tmp_path / os.fsdecode(b"junk\xfe")).mkdir()  # holds no episode: not mentioned
    handles = discover(tmp_path)
    assert [h.id for h in handles] == ["episode_1", "episode_2", "ep\\udcff"]
    for h in handles:
        str(h.path).encode("utf-8")  # printable: JSON, SQLite and terminals take it
    with pytest.raises(EpisodeReadError, match=r"the name 'ep\\udcff' is not valid UTF-8"):
        handles[2].load()
    assert handles[2].refused is not None and handles[0].refused is None
    assert handles[0].load().n_frames == handles[1].load().n_frames == 8


def test_the_watcher_skips_it_and_says_so(tmp_path: Path) -> None:
    xr(tmp_path / "task" / "episode_1")
    xr(tmp_path / "task" / BAD)
    told: list[str] = []
    assert list(scan(tmp_path, on_skip=told.append)) == [tmp_path / "task" / "episode_1"]
    assert told == [f"{tmp_path / 'task'}: folder name 'ep\\udcff' is not valid UTF-8: "
                    "skipped (rename it to assess it)"]
    assert episode_dir_of(tmp_path, tmp_path / "task" / BAD / "data.json") is None
    assert episode_dir_of(tmp_path, tmp_path / "task" / "episode_1" / "data.json") == \
        tmp_path / "task" / "episode_1"


# ---- symbolic links out of the folder given -----------------------------------------
def test_links_out_of_the_folder_are_not_followed_unless_asked(tmp_path: Path) -> None:
    outside, tree = tmp_path / "outside", tmp_path / "tree"
    xr(outside / "episode_9")
    xr(tree / "episode_1")
    (tree / "ext_dir").symlink_to(outside, target_is_directory=True)
    (tree / "inner").symlink_to(tree / "episode_1", target_is_directory=True)  # stays in
    handles = discover(tree)
    assert [h.id for h in handles] == ["episode_1", "ext_dir"]  # inner: a loop to episode_1
    with pytest.raises(EpisodeReadError, match=r"is a symbolic link out of .*tree \(to "
                                               r".*outside\): not followed"):
        handles[1].load()
    followed = discover(tree, follow_links=True)
    assert [h.id for h in followed] == ["episode_1", "episode_9"]
    assert followed[1].load().n_frames == 8


def test_a_data_json_linked_out_is_not_read_nor_echoed(tmp_path: Path) -> None:
    secret = tmp_path / "passwd"
    secret.write_text(SECRET * 20)
    episode = tmp_path / "tree" / "episode_1"
    episode.mkdir(parents=True)
    (episode / "data.json").symlink_to(secret)
    for target in (tmp_path / "tree", episode, episode / "data.json"):
        (h,) = discover(target)
        with pytest.raises(EpisodeReadError) as err:
            h.load()
        assert "symbolic link out of" in str(err.value) and "root:x" not in str(err.value)
    (h,) = discover(tmp_path / "tree", follow_links=True)
    with pytest.raises(EpisodeReadError) as err:  # read when asked: still not echoed
        h.load()
    assert "not a JSON object" in str(err.value) and "root:x" not in str(err.value)


def test_no_error_or_warning_quotes_the_file(tmp_path: Path) -> None:
    ep = tmp_path / "ep"
    ep.mkdir()
    for text in (SECRET, '{"' + SECRET.strip() + '": 1, "data": []}',
                 '{"info": {"image": {"fps": "' + SECRET.strip() + '"}}, "data": [',
                 '{"info": 1 "' + SECRET.strip() + '"'):
        (ep / "data.json").write_text(text)
        try:
            got = " ".join(read_unitree_episode(ep).warnings)
        except EpisodeReadError as e:
            got = str(e)
        assert "the-secret" not in got and "root:x" not in got, got


# ---- size ---------------------------------------------------------------------------
def _sparse_data_json(folder: Path, size: int) -> Path:
    """A recorder header, then ``size`` bytes in all (a sparse file: instant, no disk)."""
    folder.mkdir(parents=True)
    data = folder / "data.json"
    data.write_text('{"info": {"image": {"fps": 30}}, "text": {}, "data": [\n')
    os.truncate(data, size)
    return data


CAPPED_CHILD = r"""
import resource, sys
from pathlib import Path
resource.setrlimit(resource.RLIMIT_AS, (int(sys.argv[2]), int(sys.argv[2])))
from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.unitree_json import UnitreeLiveReader, read_unitree_episode
for read in (read_unitree_episode, lambda f: UnitreeLiveReader(f).poll()):
    try:
        read(Path(sys.argv[1]))
    except EpisodeReadError as e:
        print(e)
# this process's own peak (VmHWM starts again at exec; ru_maxrss would carry the forking
# parent's, the test runner's, over)
peak = next(line.split()[1] for line in open("/proc/self/status") if line.startswith("VmHWM"))
print("peak_kb", peak)
"""


def test_a_2gb_data_json_is_refused_unread_under_a_memory_limit(tmp_path: Path) -> None:
    _sparse_data_json(tmp_path / "ep", 2 * 10**9)
    limit = 1_500_000_000  # address space: far less than reading the file would take
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    out = subprocess.run([sys.executable, "-c", CAPPED_CHILD, str(tmp_path / "ep"),
                          str(limit)], capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert lines[:2] == [f"{tmp_path / 'ep' / 'data.json'}: is 1.9 GiB, more than the 256 MiB "
                         "a recording may hold: not read (not a teleoperation episode, or a "
                         "damaged file)"] * 2
    assert int(lines[2].split()[1]) < 300_000  # kB: the file was never read


def test_an_endless_value_stops_the_tail_at_a_bounded_buffer(tmp_path: Path) -> None:
    w = record(tmp_path / "ep", n=3, finish=False)
    write_raw(w, ',\n    {\n        "idx": 3,\n        "note": "')
    reader = UnitreeLiveReader(tmp_path / "ep")
    assert reader.poll() == 3
    chunk = "x" * (4 * 2**20)
    for _ in range(6):  # 24 MiB of one string that never ends, in growing steps
        write_raw(w, chunk)
        reader.poll()
    tail = reader.tail
    assert tail.broken and len(tail._buf) == 0
    assert any(f"more than {MAX_PENDING_CHARS // 2**20} MiB after the frame with idx 2 that "
               "does not end" in p for p in tail.problems)
    assert reader.episode().n_frames == 3


def test_a_large_file_is_polled_in_chunks_and_read_whole(tmp_path: Path) -> None:
    w = record(tmp_path / "ep", n=400, cams=())
    whole = read_unitree_episode(tmp_path / "ep")
    tail = DataJsonTail(w.json_path, chunk_bytes=4096)
    frames: list[object] = []
    polls = 0
    while True:
        frames += tail.poll()
        polls += 1
        if not tail.behind:
            break
    assert tail.terminated and len(frames) == 400 and polls > 10
    reader = UnitreeLiveReader(tmp_path / "ep")
    reader.tail.chunk_bytes = 4096
    assert reader.poll() == 400 and reader.terminated  # one poll: every chunk
    assert (reader.episode().state == whole.state).all()
    budgeted = UnitreeLiveReader(tmp_path / "ep")
    budgeted.tail.chunk_bytes = 4096
    first = budgeted.poll(budget_s=0.0)  # one chunk, then back to the caller
    assert 0 < first < 400 and budgeted.behind and not budgeted.terminated
    rest = 0
    while budgeted.behind:
        rest += budgeted.poll(budget_s=0.0)
    assert first + rest == 400 and budgeted.terminated
    assert (budgeted.episode().state == whole.state).all()


# ---- still recording ----------------------------------------------------------------
def test_an_unterminated_file_written_just_now_is_recording_not_aborted(
        tmp_path: Path) -> None:
    record(tmp_path / "ep", n=5, finish=False)
    (h,) = discover(tmp_path / "ep")
    ep = h.load()
    assert ep.status is EpisodeState.RECORDING
    assert any("still recording" in w for w in ep.warnings)
    then = time.time() - 60
    for p in (tmp_path / "ep" / "data.json", tmp_path / "ep" / "colors"):
        os.utime(p, (then, then))
    ep = h.load()
    assert ep.status is EpisodeState.ABORTED
    assert any("recorder killed" in w for w in ep.warnings)

