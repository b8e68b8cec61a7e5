"""Store and fingerprint timings on a tree of fake episodes.

    python bench/bench_store.py [--episodes 1000] [--images 6] [--dir PATH]

Builds N small xr_teleoperate-like episode folders (a data.json and a few images in
colors/) in a temporary folder (under --dir if given, to measure a particular disk),
then times, in seconds:

- scan:    open the store, fingerprint and upsert every episode (the first start);
- assess:  store one ~20 KB report per episode;
- startup: reopen, fingerprint every episode and ask needs_analysis for each, with
           everything already assessed (every later start); target: a few seconds;
- decide:  100 decisions, each flushed to disk (synchronous=FULL).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.store import Store, default_state_dir, episode_key


def make_tree(root: Path, episodes: int, images: int) -> list[Path]:
    """``episodes`` folders ``task/episode_NNNN`` with a data.json and ``images`` JPEGs."""
    folders = []
    for n in range(1, episodes + 1):
        folder = root / "pick_bottle" / f"episode_{n:04d}"
        (folder / "colors").mkdir(parents=True)
        (folder / "data.json").write_text('{"info": {}, "data": [' + "0," * 500 + "0]}")
        for i in range(images):
            (folder / "colors" / f"{i:06d}_color_0.jpg").write_bytes(b"\xff\xd8" + bytes(2000))
        folders.append(folder)
    return folders


def fake_report(n: int) -> dict:
    """A report of realistic size (~20 KB): a semantic trace and per-segment metrics."""
    return {"schema_version": 1, "verdict": "pass",
            "episode": {"id": f"episode_{n:04d}", "duration_s": 30.0, "frames": 900},
            "quality": {"score": 7.5, "telemetry_score": 8.0},
            "errors": {"major": 0, "minor": 1},
            "segments": [{"index": i, "t_start": 2.5 * i, "t_end": 2.5 * (i + 1),
                          "metrics": {"ldlj": 9.0 + i / 10}, "status": {"ldlj": "ok"}}
                         for i in range(12)],
            "semantic_trace": [{"t": 0.5 * i, "progress": i * 1.5, "subtask": 1 + i // 12,
                                "rationale": "The right hand moves towards the can."}
                               for i in range(60)]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--images", type=int, default=6)
    parser.add_argument("--dir", type=Path, default=None, help="where the temp tree goes")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(dir=args.dir) as tmp:
        root = Path(tmp) / "recordings"
        started = time.perf_counter()
        folders = make_tree(root, args.episodes, args.images)
        print(f"tree:    {time.perf_counter() - started:.3f} s to create {len(folders)} "
              f"episodes ({args.images} images each), not part of the figures below")
        state_dir = default_state_dir(root)

        started = time.perf_counter()
        with Store.open(state_dir) as store:
            for folder in folders:
                store.upsert_episode(episode_key(root, folder), folder, fingerprint(folder),
                                     "unitree_json", task="pick_bottle", state="complete")
        print(f"scan:    {time.perf_counter() - started:.3f} s  open + fingerprint + upsert")

        with Store.open(state_dir) as store:
            started = time.perf_counter()
            for n, folder in enumerate(folders):
                key = episode_key(root, folder)
                store.add_assessment(key, fake_report(n), fingerprint(folder))
            print(f"assess:  {time.perf_counter() - started:.3f} s  add_assessment each")

        started = time.perf_counter()
        with Store.open(state_dir) as store:
            stale = [folder for folder in folders if store.needs_analysis(
                episode_key(root, folder), fingerprint(folder), schema_version=1)]
        elapsed = time.perf_counter() - started
        assert not stale, f"{len(stale)} episodes look changed although nothing changed"
        print(f"startup: {elapsed:.3f} s  open + fingerprint + needs_analysis, all assessed")

        with Store.open(state_dir) as store:
            key = episode_key(root, folders[0])
            started = time.perf_counter()
            for i in range(100):
                store.record_decision(key, "accept" if i % 2 else "redo", "bench")
            elapsed = time.perf_counter() - started
        print(f"decide:  {elapsed:.3f} s  100 durable decisions "
              f"({elapsed * 10:.2f} ms each)")


if __name__ == "__main__":
    main()
