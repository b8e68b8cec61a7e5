"""Benchmark of the xr_teleoperate reader on a 60 s, 30 Hz, 4-camera episode.

Run as ``python bench/bench_read.py``. Writes the episode with RecorderWriter (tiny
images, but every frame references its four camera files) into a temporary folder and
prints:

- the size of data.json;
- a full read (best of 5), per episode and per frame;
- a read of the same file cut short (the recorder killed near the end);
- incremental reading: the cost of one poll that takes in ~30 new frames when the file
  is just starting, and when it is ~6 MB long. Equal costs (ratio ~1) mean a poll costs
  what the new bytes cost, not what the file size costs;
- the LeRobot reader on the 12 real episodes beside the project
  (``../shared/data/g1_inspire_pick_bottle``, skipped when absent): opening the
  dataset (its metadata), reading every episode's rows without and with the video
  probe (per episode, best of ``--repeats``), and which pyarrow modules a read loads
  (the parquet reader only: not its dataset and compute modules).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dqaf_tui.simulate.recorder import RecorderWriter
from dqaf_tui.sources.unitree_json import UnitreeLiveReader, read_unitree_episode

CAMERAS = ("color_0", "color_1", "color_2", "color_3")
REAL_DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "g1_inspire_pick_bottle"


def write_episode(folder: Path, seconds: float, fps: float) -> list[int]:
    """Record the episode; returns the size of data.json after each frame."""
    rng = np.random.default_rng(0)
    img = np.full((8, 8, 3), 100, dtype=np.uint8)
    w = RecorderWriter(folder, fps=fps)
    w.create()
    sizes = []
    q = np.zeros(26)
    for _ in range(round(seconds * fps)):
        q = q + rng.normal(0.0, 0.01, 26)
        state = {"left_arm": q[:7].tolist(), "right_arm": q[7:14].tolist(),
                 "left_ee": q[14:20].tolist(), "right_ee": q[20:].tolist()}
        action = {k: [x + 0.001 for x in v] for k, v in state.items()}
        w.add(state, action, images={c: img for c in CAMERAS})
        sizes.append(w.json_path.stat().st_size)
    w.finish()
    return sizes


def best_of(n: int, fn: Callable[[], object]) -> float:
    best = float("inf")
    for _ in range(n):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def episode_copy(src: Path, dst: Path, data: bytes) -> Path:
    """A folder with its own data.json and the source's images."""
    dst.mkdir()
    (dst / "colors").symlink_to(src / "colors")
    (dst / "data.json").write_bytes(data)
    return dst


def poll_cost(folder: Path, raw: bytes, sizes: list[int], first: int, n_new: int,
              repeats: int) -> tuple[float, int]:
    """Best time of one poll taking in frames ``first .. first + n_new - 1`` of a file
    that already holds ``first`` frames (read by an earlier, untimed poll)."""
    start = sizes[first - 1]
    stop = sizes[first + n_new - 1]
    best = float("inf")
    for _ in range(repeats):
        (folder / "data.json").write_bytes(raw[:start])
        live = UnitreeLiveReader(folder)
        live.poll()
        assert live.n_frames == first
        with open(folder / "data.json", "ab") as f:
            f.write(raw[start:stop])
        t0 = time.perf_counter()
        got = live.poll()
        best = min(best, time.perf_counter() - t0)
        assert got == n_new, got
    return best, stop - start


def bench_lerobot(root: Path, repeats: int) -> None:
    """The LeRobot figures of the module docstring."""
    import subprocess
    import sys

    from dqaf_tui.sources.lerobot import LeRobotDataset

    opened = best_of(repeats, lambda: LeRobotDataset(root))
    ds = LeRobotDataset(root)
    n = len(ds)
    rows = best_of(repeats, lambda: [h.load() for h in LeRobotDataset(root, probe_videos=False)])
    full = best_of(repeats, lambda: [h.load() for h in LeRobotDataset(root)])
    cameras = sum(len(h.load().frames) for h in ds)
    print(f"LeRobot, {n} real episodes ({cameras} with a video), best of {repeats}:")
    print(f"  open (metadata): {opened * 1e3:6.2f} ms")
    print(f"  rows only:       {rows / n * 1e3:6.2f} ms per episode")
    print(f"  rows and videos: {full / n * 1e3:6.2f} ms per episode "
          f"({(full - rows) / max(cameras, 1) * 1e3:.1f} ms per video probe)")
    code = ("import sys; from dqaf_tui.sources.lerobot import LeRobotDataset; "
            f"[h.load() for h in LeRobotDataset({str(root)!r}, probe_videos=False)]; "
            "print(sorted(m for m in sys.modules if m.startswith('pyarrow.') "
            "and m.count('.') == 1 and not m.startswith('pyarrow._')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    print(f"  pyarrow modules loaded by a read: {out}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    n_new = 30
    with tempfile.TemporaryDirectory(prefix="bench_read_") as tmp:
        root = Path(tmp)
        ep_dir = root / "episode_0001"
        t0 = time.perf_counter()
        sizes = write_episode(ep_dir, args.seconds, args.fps)
        n = len(sizes)
        raw = (ep_dir / "data.json").read_bytes()
        print(f"episode: {n} frames ({args.seconds:g} s at {args.fps:g} Hz), "
              f"{len(CAMERAS)} cameras, written in {time.perf_counter() - t0:.1f} s")
        print(f"data.json: {len(raw) / 1e6:.2f} MB ({len(raw) / n / 1e3:.2f} kB per frame)")
        print()

        ep = read_unitree_episode(ep_dir)
        assert ep.n_frames == n and len(ep.frames) == len(CAMERAS)
        full = best_of(args.repeats, lambda: read_unitree_episode(ep_dir))
        print(f"full read (best of {args.repeats}):        {full * 1e3:8.1f} ms per episode, "
              f"{full / n * 1e6:6.1f} us per frame")

        cut = sizes[n - 11] + len(raw[sizes[n - 11]:sizes[n - 10]]) // 2  # mid-frame
        cut_dir = episode_copy(ep_dir, root / "cut", raw[:cut])
        ep_cut = read_unitree_episode(cut_dir)
        assert ep_cut.n_frames == n - 10, ep_cut.n_frames
        unterminated = best_of(args.repeats, lambda: read_unitree_episode(cut_dir))
        print(f"unterminated read (best of {args.repeats}): {unterminated * 1e3:8.1f} ms "
              f"({ep_cut.n_frames} frames, status {ep_cut.status.value})")
        print()

        grow_dir = episode_copy(ep_dir, root / "growing", b"")
        early, early_bytes = poll_cost(grow_dir, raw, sizes, n_new, n_new, args.repeats)
        late_first = n - n_new - 1
        late, late_bytes = poll_cost(grow_dir, raw, sizes, late_first, n_new, args.repeats)
        print(f"incremental poll of {n_new} new frames (best of {args.repeats}):")
        print(f"  at the start (file {sizes[n_new - 1] / 1e6:5.2f} MB, "
              f"{early_bytes / 1e3:.0f} kB new): {early * 1e3:7.2f} ms")
        print(f"  near the end (file {sizes[late_first - 1] / 1e6:5.2f} MB, "
              f"{late_bytes / 1e3:.0f} kB new): {late * 1e3:7.2f} ms")
        print(f"  ratio end / start: {late / early:.2f} (flat = proportional to the new bytes)")

        live = UnitreeLiveReader(ep_dir)
        live.poll()
        snap = best_of(args.repeats, live.episode)
        print(f"  episode() snapshot of all {n} frames: {snap * 1e3:.1f} ms")
        shutil.rmtree(root / "growing")
    if (REAL_DATA / "meta" / "info.json").is_file():
        print()
        bench_lerobot(REAL_DATA, args.repeats)


if __name__ == "__main__":
    main()
