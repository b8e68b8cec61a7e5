"""Load an export with LeRobot's own loader and read every frame, video frames included.

Run it with the Python of a separate environment that has ``lerobot`` (it pulls torch,
so it is not a dependency of dqaf-tui), e.g.::

    python3 -m venv /work/lerobot-venv
    /work/lerobot-venv/bin/pip install torch==2.13.0 && /work/lerobot-venv/bin/pip install lerobot
    /work/lerobot-venv/bin/python bench/check_lerobot_load.py OUT [OUT ...]

Each export is loaded with ``LeRobotDataset(repo_id, root=OUT)`` by the installed
lerobot in the format it reads: lerobot 0.4 reads v3.0 only (it refuses v2.1 with
BackwardCompatibilityError), so a v2.1 export is first converted with lerobot's own
``convert_dataset_v21_to_v30`` (which reads the v2.1 layout: ``episodes.jsonl``,
``episodes_stats.jsonl``, ``tasks.jsonl``, one file per episode) in a temporary copy;
lerobot 0.3 reads v2.1 directly (and then checks ``timestamp`` against ``1/fps``
itself) and cannot read v3.0, which is reported as skipped.

For every frame it checks: all features present, ``observation.state`` / ``action`` of
the declared shape, each camera a (3, H, W) float image in [0, 1], ``timestamp ==
frame_index / fps``, ``index`` running 0..N-1, a task text; per episode, the frames
match ``length``, the episode's ``dqaf/...`` columns are there, and its statistics
equal those LeRobot's ``get_feature_stats`` computes over its rows (``std`` up to
LeRobot's float32 rounding of its variance). Prints one line per dataset and exits 1
on the first failure. Video is decoded with torchcodec when it loads (it needs the
system's FFmpeg libraries), else with PyAV.
"""

from __future__ import annotations

import json
import shutil
import sys
import tempfile
import time
from pathlib import Path


def _convert_v21(root: Path, work: Path) -> Path:
    from lerobot.datasets.v30.convert_dataset_v21_to_v30 import convert_dataset

    repo = "local/export"
    copy = work / repo
    shutil.copytree(root, copy)
    convert_dataset(repo_id=repo, root=str(work), push_to_hub=False, force_conversion=True)
    return copy


def _backend() -> str:
    try:
        from torchcodec.decoders import VideoDecoder  # noqa: F401
    except Exception:  # torchcodec wheels need the system's FFmpeg libraries
        return "pyav"
    return "torchcodec"


def _numpy(column):  # the column in its own dtype: float32 vectors, int64 indices
    import pyarrow as pa

    arr = column.combine_chunks()
    if pa.types.is_fixed_size_list(arr.type) or pa.types.is_list(arr.type):
        return arr.flatten().to_numpy().reshape(len(arr), -1)
    return arr.to_numpy()


def check_stats(root: Path) -> int:
    """Each episode's vector statistics against LeRobot's ``get_feature_stats`` over the
    episode's rows: min/max/mean/std/count equal (float32 rounding), the quantiles
    within 2 of LeRobot's 5000 histogram bins. Returns the number of values compared."""
    import numpy as np
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import get_feature_stats

    tables = [pq.read_table(p) for p in sorted((root / "data").glob("*/*.parquet"))]
    rows = [r for p in sorted((root / "meta" / "episodes").glob("*/*.parquet"))
            for r in pq.read_table(p).to_pylist()]
    legacy = root / "meta" / "episodes_stats.jsonl"
    if not rows and legacy.is_file():  # v2.1: the same statistics, one JSON line each
        for line in legacy.read_text().splitlines():
            rec = json.loads(line)
            row = {"episode_index": rec["episode_index"]}
            for key, st in rec["stats"].items():
                row.update({f"stats/{key}/{name}": v for name, v in st.items()})
            rows.append(row)
    compared = 0
    for row in rows:
        e = row["episode_index"]
        for key in ("observation.state", "action", "timestamp", "frame_index", "index"):
            parts = [t.filter(np.asarray(t["episode_index"].to_numpy() == e))[key]
                     for t in tables]
            values = np.concatenate([_numpy(c) for c in parts if len(c)])
            ref = get_feature_stats(values, axis=0, keepdims=values.ndim == 1)
            for stat in ("min", "max", "mean", "count"):
                mine = np.asarray(row[f"stats/{key}/{stat}"], dtype=np.float64)
                assert np.allclose(mine, np.asarray(ref[stat], dtype=np.float64), rtol=1e-5,
                                   atol=1e-6), (e, key, stat, mine, ref[stat])
                compared += mine.size
            # LeRobot takes sqrt(E[x^2] - E[x]^2) in float32: its variance is off by
            # float32 rounding of E[x^2]; ours is the float64 value
            mine = np.asarray(row[f"stats/{key}/std"], dtype=np.float64)
            mean_sq = np.mean(values.astype(np.float64) ** 2, axis=0)
            assert np.all(np.abs(mine ** 2 - np.asarray(ref["std"], dtype=np.float64) ** 2)
                          <= 1e-5 * (1.0 + mean_sq)), (e, key, "std", mine, ref["std"])
            compared += mine.size
            for q in ("q01", "q10", "q50", "q90", "q99"):
                if f"stats/{key}/{q}" not in row:
                    continue
                mine = np.asarray(row[f"stats/{key}/{q}"], dtype=np.float64)
                assert np.allclose(mine, np.asarray(ref[q], dtype=np.float64), rtol=1e-5,
                                   atol=1e-6), (e, key, q, mine, ref[q])
                compared += mine.size
    return compared


def check(root: Path) -> str:
    from lerobot.datasets.lerobot_dataset import CODEBASE_VERSION, LeRobotDataset

    info = json.loads((root / "meta" / "info.json").read_text())
    version = info["codebase_version"]
    if CODEBASE_VERSION == "v2.1" and version != "v2.1":
        return f"{root}: {version}: skipped (this lerobot reads {CODEBASE_VERSION} only)"
    with tempfile.TemporaryDirectory() as tmp:
        convert = version == "v2.1" and CODEBASE_VERSION != "v2.1"
        loaded_root = _convert_v21(root, Path(tmp)) if convert else root
        backend = _backend()
        t0 = time.perf_counter()
        ds = LeRobotDataset("local/export", root=loaded_root, video_backend=backend)
        feats = ds.meta.features
        fps = ds.meta.fps
        cams = ds.meta.video_keys
        n = len(ds)
        assert n == info["total_frames"], (n, info["total_frames"])
        assert ds.meta.total_episodes == info["total_episodes"]
        lengths: dict[int, int] = {}
        for i in range(n):
            item = ds[i]
            for key in ("observation.state", "action"):
                assert tuple(item[key].shape) == tuple(feats[key]["shape"]), (key, item[key].shape)
            for cam in cams:
                img = item[cam]
                h, w, _ = feats[cam]["shape"]
                assert tuple(img.shape) == (3, h, w), (cam, img.shape)
                assert float(img.min()) >= 0.0 and float(img.max()) <= 1.0
            fi = int(item["frame_index"])
            assert abs(float(item["timestamp"]) - fi / fps) < 1e-4, (i, item["timestamp"], fi)
            assert int(item["index"]) == i
            assert isinstance(item["task"], str) and item["task"]
            ep = int(item["episode_index"])
            lengths[ep] = lengths.get(ep, 0) + 1
        eps = ds.meta.episodes
        for k in range(ds.meta.total_episodes):
            row = eps[k]
            assert row["length"] == lengths.get(k), (k, row["length"], lengths.get(k))
            extra = {c: row[c] for c in row if str(c).startswith("dqaf/")}
            if version == "v3.0" or not convert:
                assert "dqaf/score" in extra and "dqaf/decision" in extra, sorted(row)
        dt = time.perf_counter() - t0
        compared = check_stats(loaded_root)
    return (f"{root}: {version} loaded by lerobot as {CODEBASE_VERSION} ({backend} video): "
            f"{ds.meta.total_episodes} episodes, {n} frames, {len(cams)} cameras read in "
            f"{dt:.1f} s, {compared} statistics equal to lerobot's: OK")


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__)
        return 2
    import lerobot

    print(f"lerobot {getattr(lerobot, '__version__', '?')}")
    for arg in argv:
        try:
            print(check(Path(arg)))
        except Exception as e:
            print(f"{arg}: FAILED: {type(e).__name__}: {e}")
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
