"""The LeRobot writer's parts: the trim span, LeRobot's statistics, the dataset written
from synthetic episodes (read back with our reader, video included), and the schema
check, which must name every required field that goes missing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dqaf_tui.curation import lerobot_layout as L
from dqaf_tui.curation.lerobot_schema import problems
from dqaf_tui.curation.lerobot_stats import aggregate, image_stats, sample_indices, vector_stats
from dqaf_tui.curation.lerobot_writer import DatasetWriter
from dqaf_tui.curation.trim import kept_span
from dqaf_tui.episode import Episode, SourceFormat
from dqaf_tui.robots import PROFILES
from dqaf_tui.sources.lerobot import LeRobotDataset

FPS = 30
H, W = 64, 96


def test_kept_span_cuts_whole_periods() -> None:
    t = np.arange(100) / FPS                     # duration 100/30 s
    assert kept_span(t) == kept_span(t, 0.0, 0.0)
    s = kept_span(t)
    assert (s.start, s.stop, s.kept) == (0, 100, 100)
    s = kept_span(t, 0.5, 0.3)                   # keep t in [0.5, 99/30 - 0.3]
    assert (s.start, s.stop) == (15, 91)
    assert (s.cut_start, s.cut_end) == (15, 9)
    s = kept_span(t, 0.367, 0.0)                 # rows at 0 .. 11/30 = 0.3667 are cut
    assert s.start == 12
    assert kept_span(t, 3.0, 3.0).kept == 0
    assert kept_span(t[:0]).kept == 0


def test_vector_and_image_stats_follow_lerobot() -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(size=(200, 3)).astype(np.float32)
    st = vector_stats(x, quantiles=True)
    assert np.allclose(st["mean"], x.astype(np.float64).mean(axis=0))
    assert np.allclose(st["std"], x.astype(np.float64).std(axis=0))
    assert st["count"] == [200]
    # LeRobot's histogram estimate: the quantile lies among the order statistics near it
    xs = np.sort(x, axis=0)
    assert np.all((xs[98] <= np.asarray(st["q50"])) & (np.asarray(st["q50"]) <= xs[101]))
    assert np.all(np.asarray(st["q01"]) < np.asarray(st["q10"]))
    assert "q01" not in vector_stats(x, quantiles=False)
    assert vector_stats(np.arange(5), False)["max"] == [4.0]
    # LeRobot's sample sizes: every frame up to 100, then N ** 0.75
    assert sample_indices(50) == list(range(50))
    assert len(sample_indices(1000)) == 177 and sample_indices(1000)[-1] == 999
    img = np.zeros((4, 4, 3), dtype=np.uint8)
    img[..., 0] = 255
    ist = image_stats([img, img], quantiles=False)
    assert ist["mean"] == [[[1.0]], [[0.0]], [[0.0]]] and ist["count"] == [2]
    a, b = x[:50], x[50:]
    agg = aggregate([{"f": vector_stats(a, True)}, {"f": vector_stats(b, True)}])["f"]
    whole = vector_stats(x, True)
    for k in ("min", "max", "mean", "std"):
        assert np.allclose(agg[k], whole[k]), k
    assert agg["count"] == [200]


class Colors:
    """A camera whose frame ``i`` is one flat colour, at ``times``."""

    camera = "head"

    def __init__(self, times: np.ndarray) -> None:
        self._times = times

    def times(self) -> np.ndarray:
        return self._times

    def read(self, index: int, max_side: int | None = 448) -> np.ndarray | None:
        return np.full((H, W, 3), (index * 7) % 200 + 20, dtype=np.uint8)


def episode(n: int, seed: int, image_every: int = 1) -> Episode:
    prof = PROFILES["g1_inspire"]
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FPS
    state = rng.uniform(-1, 1, size=(n, prof.dim))
    ep = Episode(id=f"ep{seed}", path=Path("/nowhere"), source_format=SourceFormat.UNITREE_JSON,
                 robot=prof, fps=FPS, t=t, state=state, command=state + 0.01)
    ep.frames["head"] = Colors(t[::image_every])
    return ep


def write(root: Path, version: str, episodes: list[tuple[Episode, int, int]]) -> dict:
    w = DatasetWriter(root, version, FPS, PROFILES["g1_inspire"].joint_names,
                      {"head": (H, W)}, "g1_inspire")
    for ep, start, stop in episodes:
        span = kept_span(ep.t, start / FPS, (ep.n_frames - stop) / FPS)
        assert (span.start, span.stop) == (start, stop)
        w.add(ep, span, "pick", {"dqaf/source_key": ep.id, "dqaf/score": 7.5,
                                 "dqaf/telemetry_score": 7.0, "dqaf/verdict": "pass",
                                 "dqaf/decision": None, "dqaf/assessment_id": 1,
                                 "dqaf/cut_start_s": 0.0, "dqaf/cut_end_s": 0.0})
    return w.finish()


@pytest.mark.parametrize("version", [L.V30, L.V21])
def test_written_dataset_reads_back(tmp_path: Path, version: str) -> None:
    a, b = episode(40, 1), episode(25, 2, image_every=5)
    root = tmp_path / "ds"
    info = write(root, version, [(a, 5, 35), (b, 0, 25)])
    assert (info["total_episodes"], info["total_frames"], info["total_tasks"]) == (2, 55, 1)
    assert info["features"]["observation.images.head"]["info"]["video.fps"] == FPS
    assert problems(root) == []
    back = {h.index: h.load() for h in LeRobotDataset(root)}
    assert np.array_equal(back[0].state, a.state[5:35].astype(np.float32))
    assert np.array_equal(back[1].command, b.command.astype(np.float32))
    assert back[0].t[0] == 0.0 and back[1].t[-1] == pytest.approx(24 / FPS, abs=1e-6)
    # one video frame per row: the image nearest the row's source time
    cam = back[0].frames["head"]
    assert len(cam.times()) == 30
    for j in (0, 13, 29):
        got = cam.read(j, max_side=None)
        assert got is not None and abs(float(got.mean()) - ((5 + j) * 7) % 200 - 20) < 6
    cam = back[1].frames["head"]                 # a 6 Hz camera under 30 Hz rows
    assert len(cam.times()) == 25
    got = cam.read(7, max_side=None)             # nearest image: index 1 (t = 5/30)
    assert got is not None and abs(float(got.mean()) - 27) < 6
    if version == L.V30:
        rows = pq.read_table(root / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
        assert rows[1]["videos/observation.images.head/from_timestamp"] == pytest.approx(1.0)
        assert (rows[1]["dataset_from_index"], rows[1]["dataset_to_index"]) == (30, 55)
        assert rows[0]["dqaf/score"] == 7.5 and rows[0]["dqaf/decision"] is None
        assert len(rows[0]["stats/observation.state/q99"]) == 26
        tasks = pq.read_table(root / "meta/tasks.parquet")
        assert json.loads(tasks.schema.metadata[b"pandas"])["index_columns"] == ["task"]
    else:
        lines = (root / "meta/episodes.jsonl").read_text().splitlines()
        assert json.loads(lines[1])["length"] == 25


def test_same_input_same_bytes(tmp_path: Path) -> None:
    for name in ("one", "two"):
        write(tmp_path / name, L.V30, [(episode(30, 3), 2, 28)])
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*")
                   if p.is_file())
    assert len(files) == 6
    for f in files:
        assert (tmp_path / "one" / f).read_bytes() == (tmp_path / "two" / f).read_bytes(), f


@pytest.fixture(scope="module")
def datasets(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("schema")
    out = {}
    for version in (L.V30, L.V21):
        root = base / version
        write(root, version, [(episode(20, 4), 0, 20)])
        out[version] = root
    return out


def copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


REQUIRED = {L.V30: ["codebase_version", "fps", "features", "total_frames", "data_path",
                    "video_path", "splits", "chunks_size", "data_files_size_in_mb",
                    "video_files_size_in_mb", "robot_type", "total_tasks"],
            L.V21: ["fps", "total_episodes", "total_videos", "total_chunks", "data_path"]}


@pytest.mark.parametrize(("version", "field"),
                         [(v, f) for v, fields in REQUIRED.items() for f in fields])
def test_schema_names_a_missing_info_field(datasets: dict[str, Path], tmp_path: Path,
                                           version: str, field: str) -> None:
    root = copy(datasets[version], tmp_path / "ds")
    assert problems(root) == []
    path = root / L.INFO_PATH
    info = json.loads(path.read_text())
    del info[field]
    path.write_text(json.dumps(info))
    found = problems(root)
    assert found and any(field in p for p in found), found


@pytest.mark.parametrize("column", ["dataset_from_index", "length", "data/file_index",
                                    "videos/observation.images.head/from_timestamp",
                                    "stats/observation.state/std", "stats/timestamp/count"])
def test_schema_names_a_missing_episode_column(datasets: dict[str, Path], tmp_path: Path,
                                               column: str) -> None:
    root = copy(datasets[L.V30], tmp_path / "ds")
    path = root / "meta/episodes/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    pq.write_table(table.drop_columns([column]), path)
    found = problems(root)
    name = column.rsplit("/", 1)[-1]
    assert found and any(name in p for p in found), found


def test_schema_v21_episode_and_stats_lines(datasets: dict[str, Path], tmp_path: Path) -> None:
    root = copy(datasets[L.V21], tmp_path / "ds")
    path = root / L.V21_EPISODES_PATH
    row = json.loads(path.read_text())
    del row["length"]
    path.write_text(json.dumps(row) + "\n")
    assert any("lacks length" in p for p in problems(root))
    root = copy(datasets[L.V21], tmp_path / "ds2")
    path = root / L.V21_EPISODES_STATS_PATH
    row = json.loads(path.read_text())
    del row["stats"]["action"]["count"]
    path.write_text(json.dumps(row) + "\n")
    assert any("action lack count" in p for p in problems(root))
    root = copy(datasets[L.V21], tmp_path / "ds3")
    (root / L.V21_TASKS_PATH).unlink()
    assert any("tasks.jsonl is missing" in p for p in problems(root))


def test_schema_checks_the_rows(datasets: dict[str, Path], tmp_path: Path) -> None:
    root = copy(datasets[L.V30], tmp_path / "ds")
    path = root / "data/chunk-000/file-000.parquet"
    table = pq.read_table(path)
    ts = table["timestamp"].to_numpy() + np.float32(0.01)
    table = table.set_column(table.schema.get_field_index("timestamp"), "timestamp",
                             pa.array(ts, type=pa.float32()))
    pq.write_table(table, path)
    assert any("timestamp is not frame_index / fps" in p for p in problems(root))
    root = copy(datasets[L.V30], tmp_path / "ds2")
    next((root / "videos").rglob("*.mp4")).unlink()
    assert any("is missing" in p for p in problems(root))
