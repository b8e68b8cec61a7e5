"""LeRobot ``data_path`` / ``video_path`` templates: only the documented fields, small
integer formats and paths inside the dataset folder; anything else a one-line error."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from fixtures_writers import VIDEO_KEY, synthetic_episode, write_lerobot

from dqaf_tui.errors import EpisodeReadError
from dqaf_tui.sources.lerobot import LeRobotDataset
from dqaf_tui.sources.lerobot_meta import TemplateError, check_template, fill

V21_FIELDS = frozenset({"episode_chunk", "episode_index"})


def dataset(root: Path, version: str = "v2.1", videos: bool = False) -> Path:
    eps = [synthetic_episode(n=40 + 5 * i, seed=i) for i in range(2)]
    return write_lerobot(root, eps, version=version,  # type: ignore[arg-type]
                         video_episodes=(0,) if videos else ())


def set_info(root: Path, **changes: object) -> None:
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    info.update(changes)
    path.write_text(json.dumps(info))


def test_a_data_path_leaving_the_dataset_never_opens_the_file(tmp_path: Path) -> None:
    """The file outside is a perfectly readable episode: were it opened, it would be
    read and assessed as if it belonged to the dataset."""
    root = dataset(tmp_path / "sets" / "ds")
    outside = tmp_path / "outside"
    shutil.copytree(root / "data", outside / "data")
    set_info(root, data_path="../../outside/data/chunk-{episode_chunk:03d}/"
                             "episode_{episode_index:06d}.parquet")
    with pytest.raises(EpisodeReadError) as err:
        LeRobotDataset(root)
    msg = str(err.value)
    assert "info.json" in msg and "data_path" in msg and "inside the dataset" in msg
    assert "\n" not in msg


@pytest.mark.parametrize("template", [
    "/etc/hostname",
    "../../../../etc/hostname",
    "data/../../ds2/episode_{episode_index:06d}.parquet",
])
def test_absolute_or_escaping_paths_are_refused(tmp_path: Path, template: str) -> None:
    root = dataset(tmp_path / "ds")
    set_info(root, data_path=template)
    with pytest.raises(EpisodeReadError, match="not a path inside the dataset folder"):
        LeRobotDataset(root)


def test_a_video_key_that_climbs_out_is_refused(tmp_path: Path) -> None:
    """``video_key`` comes from the feature names of info.json: ``../`` in one must
    not lead the video path out of the dataset either."""
    root = dataset(tmp_path / "ds", videos=True)
    info = json.loads((root / "meta" / "info.json").read_text())
    info["features"]["../../../../etc"] = info["features"].pop(VIDEO_KEY)
    (root / "meta" / "info.json").write_text(json.dumps(info))
    with pytest.raises(EpisodeReadError, match=r"video_path .* not a path inside"):
        LeRobotDataset(root)


@pytest.mark.parametrize(("template", "words"), [
    ("data/{episode_index.__class__.__init__.__globals__}.parquet", "must be one of"),
    ("data/{episode_index[0]}.parquet", "must be one of"),
    ("data/{episode_index!r}.parquet", "only plain fields"),
    ("data/{0}.parquet", "must be one of"),
    ("data/{}.parquet", "must be one of"),
    ("data/{chunk_index:03d}.parquet", "must be one of"),  # a v3.0 field in v2.1
    ("data/{episode_index:s}.parquet", "only integer formats"),
    ("data/{episode_index:0>40}.parquet", "only integer formats"),
    ("data/{episode_index:021d}.parquet", "width at most 20"),
    ("data/{episode_index:{episode_chunk}}.parquet", "only integer formats"),
    ("data/{episode_index.parquet", "not a path template"),
    ("data/\x00{episode_index}.parquet", "NUL"),
])
def test_fields_and_formats_outside_the_documented_ones_are_refused(
        tmp_path: Path, template: str, words: str) -> None:
    root = dataset(tmp_path / "ds")
    set_info(root, data_path=template)
    with pytest.raises(EpisodeReadError) as err:
        LeRobotDataset(root)
    msg = str(err.value)
    assert words in msg and "data_path" in msg and "\n" not in msg
    assert "{'__name__'" not in msg  # no Python object dumped


def test_a_gigantic_width_fails_fast_in_little_memory(tmp_path: Path) -> None:
    """``{episode_index:0>400000000}`` once built a 400 MB name per episode (51 s and
    7.7 GB): under a 3 GB address-space cap the command must end within seconds with
    one line on stderr."""
    root = dataset(tmp_path / "ds")
    set_info(root, data_path="data/chunk-000/episode_{episode_index:0>400000000}.parquet")

    def cap() -> None:
        limit = 3 * 1024 ** 3
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

    t0 = time.monotonic()
    p = subprocess.run([sys.executable, "-m", "dqaf_tui", "analyze", str(root), "--json",
                        "--no-vlm"], capture_output=True, text=True, timeout=120,
                       preexec_fn=cap, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    elapsed = time.monotonic() - t0
    assert p.returncode == 1, p.stderr[-500:]
    lines = p.stderr.strip().splitlines()
    assert "Traceback" not in p.stderr and len(lines) == 1
    assert "only integer formats" in lines[0] and len(lines[0]) < 400
    assert elapsed < 20


@pytest.mark.parametrize("version", ["v2.1", "v3.0"])
def test_documented_templates_with_other_layouts_still_read(tmp_path: Path,
                                                           version: str) -> None:
    """Templates may move the files around inside the dataset: the documented fields
    with other widths, in other folders, are filled and read."""
    root = dataset(tmp_path / "ds", version=version)
    if version == "v2.1":
        new = "parts/c{episode_chunk:02d}/ep{episode_index}.parquet"
        for i in range(2):
            dst = root / new.format(episode_chunk=0, episode_index=i)
            dst.parent.mkdir(parents=True, exist_ok=True)
            (root / f"data/chunk-000/episode_{i:06d}.parquet").rename(dst)
    else:
        new = "./parts/{chunk_index}/f{file_index:04d}.parquet"
        dst = root / new.format(chunk_index=0, file_index=0)
        dst.parent.mkdir(parents=True, exist_ok=True)
        (root / "data/chunk-000/file-000.parquet").rename(dst)
    set_info(root, data_path=new)
    eps = [h.load() for h in LeRobotDataset(root)]
    assert [e.n_frames for e in eps] == [40, 45]


def test_check_template_and_fill_contract() -> None:
    assert check_template("data/{episode_index:06d}.parquet", "data_path", V21_FIELDS) \
        == "data/{episode_index:06d}.parquet"
    assert fill("a/{episode_index:03d}/{episode_index}", "data_path", episode_index=7) \
        == "a/007/7"
    with pytest.raises(TemplateError, match="is not a string"):
        check_template(5, "data_path", V21_FIELDS)
    with pytest.raises(TemplateError, match="not a path inside"):
        fill("{video_key}/x.mp4", "video_path", video_key="..")
    with pytest.raises(TemplateError, match="not a path inside"):
        fill("{video_key}", "video_path", video_key=".")
