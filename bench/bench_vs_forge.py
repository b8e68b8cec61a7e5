"""``dqaf-tui analyze --no-vlm`` against Forge's ``forge quality`` on the same LeRobot dataset.

    python bench/bench_vs_forge.py [--episodes 100] [--runs 3] [--forge-venv DIR]
                                   [--data DIR] [--keep DIR] [--against REV]

1. Builds a LeRobot v2.1 dataset of ``--episodes`` episodes in a temporary folder (never
   inside the project) from the real episodes of ``--data`` (default: the 12 real G1
   episodes of ``../shared/data/g1_inspire_pick_bottle``), taken in turn: episode ``k``
   is a copy of source episode ``k mod 12`` whose ``episode_index`` and ``index``
   columns are rewritten (so that every reader sees one consistent dataset), its video
   a symbolic link to the source's when there is one, and ``meta/`` (info.json,
   episodes.jsonl, episodes_stats.jsonl, tasks.jsonl) written for the new episode list.
2. Makes Forge's own virtual environment when it is missing (``python3 -m venv DIR``,
   then ``pip install forge-robotics pyarrow pandas``: its LeRobot reader needs
   pyarrow and pandas, which its base install lacks).
3. Runs, as whole processes, once each to warm up (compiled modules cached, as an
   installed program has them; files in the page cache), then alternating, ``--runs``
   times each (the median is printed):

   - ``forge quality DATASET --export report.json``;
   - ``dqaf-tui analyze DATASET --json --no-vlm --jobs 1`` (one process);
   - ``dqaf-tui analyze DATASET --json --no-vlm`` (default worker processes);

   (with ``--against REV`` also ``analyze --jobs 1`` of the package as it was at git
   revision ``REV``, exported to a temporary folder: before and after), and prints
   the wall times, episodes per second, the CPU seconds (user + system:
   the figure to read on a busy machine) and the ratios Forge / dqaf-tui (target: at
   least 5x in one process). Both must have assessed every episode.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

HERE = Path(__file__).resolve().parent
DEFAULT_DATA = HERE.parent.parent / "shared" / "data" / "g1_inspire_pick_bottle"
DEFAULT_FORGE_VENV = Path("/work/forge-venv")
DATA_TPL = "data/chunk-{chunk:03d}/episode_{index:06d}.parquet"
VIDEO_TPL = "videos/chunk-{chunk:03d}/{key}/episode_{index:06d}.mp4"


def _jsonl(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def build_dataset(src: Path, dst: Path, n: int) -> int:
    """``n`` episodes in ``dst`` made from those of ``src`` in turn (module docstring);
    returns the number of frames."""
    info = json.loads((src / "meta" / "info.json").read_text())
    chunks = int(info.get("chunks_size") or 1000)
    episodes = sorted(_jsonl(src / "meta" / "episodes.jsonl"),
                      key=lambda r: int(r["episode_index"]))  # type: ignore[call-overload]
    stats = {int(r["episode_index"]): r  # type: ignore[call-overload]
             for r in _jsonl(src / "meta" / "episodes_stats.jsonl")}
    video_keys = [k for k, v in info["features"].items() if v.get("dtype") == "video"]
    out_eps, out_stats, frames = [], [], 0
    for k in range(n):
        rec = episodes[k % len(episodes)]
        i = int(rec["episode_index"])  # type: ignore[call-overload]
        s_chunk, d_chunk = i // chunks, k // chunks
        table = pq.read_table(src / DATA_TPL.format(chunk=s_chunk, index=i))
        rows = table.num_rows
        for name, values in (("episode_index", [k] * rows),
                             ("index", list(range(frames, frames + rows)))):
            if name in table.column_names:
                pos = table.column_names.index(name)
                table = table.set_column(pos, table.schema.field(name),
                                         pa.array(values, type=table.schema.field(name).type))
        target = dst / DATA_TPL.format(chunk=d_chunk, index=k)
        target.parent.mkdir(parents=True, exist_ok=True)
        pq.write_table(table, target)
        for key in video_keys:
            video = src / VIDEO_TPL.format(chunk=s_chunk, key=key, index=i)
            if video.is_file():
                link = dst / VIDEO_TPL.format(chunk=d_chunk, key=key, index=k)
                link.parent.mkdir(parents=True, exist_ok=True)
                link.symlink_to(video.resolve())
        out_eps.append({**rec, "episode_index": k, "length": rows})
        if i in stats:
            out_stats.append({**stats[i], "episode_index": k})
        frames += rows
    meta = dst / "meta"
    meta.mkdir(parents=True, exist_ok=True)
    info.update(total_episodes=n, total_frames=frames, total_chunks=-(-n // chunks),
                total_videos=sum(1 for _ in (dst / "videos").rglob("*.mp4"))
                if (dst / "videos").is_dir() else 0,
                splits={"train": f"0:{n}"})
    (meta / "info.json").write_text(json.dumps(info, indent=4))
    (meta / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in out_eps))
    (meta / "episodes_stats.jsonl").write_text("".join(json.dumps(r) + "\n"
                                                       for r in out_stats))
    shutil.copyfile(src / "meta" / "tasks.jsonl", meta / "tasks.jsonl")
    return frames


def ensure_forge(venv: Path) -> Path:
    """The ``forge`` program of ``venv``, made (module docstring) if missing."""
    forge = venv / "bin" / "forge"
    if not forge.exists():
        print(f"making Forge's environment in {venv} ...", flush=True)
        subprocess.run(["python3", "-m", "venv", str(venv)], check=True)
        subprocess.run([str(venv / "bin" / "pip"), "install", "-q", "forge-robotics",
                        "pyarrow", "pandas"], check=True)
    return forge


def program_env(tree: Path | None = None) -> dict[str, str]:
    """The environment of an installed program: its compiled modules are cached (pip
    compiles them at install; ``PYTHONDONTWRITEBYTECODE``, set on some machines, would
    make every run of the project's editable install compile them again). With
    ``tree``, the package of that folder first on ``PYTHONPATH``."""
    env = dict(os.environ)
    env.pop("PYTHONDONTWRITEBYTECODE", None)
    if tree is not None:
        env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def export_tree(rev: str, dst: Path) -> Path:
    """The project's tree at git revision ``rev``, exported to ``dst``."""
    dst.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(HERE.parent), "archive", rev], check=True,
                             capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(dst)], input=archive, check=True)
    return dst


def timed(cmd: list[str], cwd: Path, tree: Path | None = None) -> tuple[float, float, bytes]:
    """Wall seconds of one whole process, the CPU seconds (user + system) of it and its
    children, and its stdout; fails loudly."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, capture_output=True, env=program_env(tree))
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if p.returncode != 0:
        raise SystemExit(f"{cmd[0]} failed ({p.returncode}): "
                         f"{p.stderr.decode(errors='replace')[-2000:]}")
    return wall, cpu, p.stdout


def forge_episodes(report: Path) -> int:
    """Episodes scored in Forge's exported report."""
    data = json.loads(report.read_text())
    for key in ("episodes", "per_episode", "episode_reports", "results"):
        if isinstance(data.get(key), list):
            return len(data[key])
    return int(data.get("num_episodes") or data.get("total_episodes") or -1)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA)
    ap.add_argument("--forge-venv", type=Path, default=DEFAULT_FORGE_VENV)
    ap.add_argument("--keep", type=Path, help="build the dataset here (reused if present)")
    ap.add_argument("--against", metavar="REV",
                    help="also time the package as it was at git revision REV (--jobs 1)")
    a = ap.parse_args(argv)
    if not (a.data / "meta" / "info.json").is_file():
        print(f"no LeRobot dataset at {a.data}: nothing to compare")
        return 1
    forge = ensure_forge(a.forge_venv)
    dqaf = Path(sys.executable).with_name("dqaf-tui")
    with tempfile.TemporaryDirectory() as tmp_name:
        tmp = Path(tmp_name)
        ds = a.keep or tmp / "g1_repeated"
        if not (ds / "meta" / "info.json").is_file():
            frames = build_dataset(a.data, ds, a.episodes)
            print(f"dataset: {a.episodes} episodes, {frames} frames, from the "
                  f"{len(_jsonl(a.data / 'meta' / 'episodes.jsonl'))} of {a.data}")
        env_note = f"{os.cpu_count()} CPUs"
        py = str(Path(sys.executable))
        cmds: dict[str, tuple[list[str], Path | None]] = {
            "forge quality": ([str(forge), "quality", str(ds), "--export",
                               str(tmp / "forge.json")], None),
            "dqaf-tui --jobs 1": ([str(dqaf), "analyze", str(ds), "--json", "--no-vlm",
                                   "--jobs", "1"], None),
            "dqaf-tui (default jobs)": ([str(dqaf), "analyze", str(ds), "--json",
                                         "--no-vlm"], None),
        }
        if a.against:  # the package as it was, run from a neutral folder (tmp)
            before = export_tree(a.against, tmp / "before")
            cmds[f"dqaf-tui@{a.against} --jobs 1"] = (
                [py, "-m", "dqaf_tui", "analyze", str(ds), "--json", "--no-vlm", "--jobs",
                 "1"], before)
        walls: dict[str, list[float]] = {k: [] for k in cmds}
        cpus: dict[str, list[float]] = {k: [] for k in cmds}
        for cmd, tree in cmds.values():  # warm-up: compiled modules and file cache
            timed(cmd, tmp, tree)
        for _ in range(a.runs):
            for name, (cmd, tree) in cmds.items():
                wall, cpu, out = timed(cmd, tmp, tree)
                walls[name].append(wall)
                cpus[name].append(cpu)
                if name.startswith("dqaf"):
                    n = out.count(b"\n")
                    if n != a.episodes or b'"error"' in out:
                        raise SystemExit(f"{name}: {n} reports for {a.episodes} episodes")
        n_forge = forge_episodes(tmp / "forge.json")
        if n_forge != a.episodes:
            raise SystemExit(f"forge quality scored {n_forge} of {a.episodes} episodes")
    med = {k: statistics.median(v) for k, v in walls.items()}
    cpu = {k: statistics.median(v) for k, v in cpus.items()}
    print(f"median of {a.runs} runs, whole process, {a.episodes} episodes ({env_note}; "
          f"load average {os.getloadavg()[0]:.1f}):")
    for name, s in med.items():
        print(f"  {name:24s} {s:6.2f} s wall  {a.episodes / s:7.1f} episodes/s  "
              f"{cpu[name]:6.2f} s CPU")
    f = med["forge quality"]
    one, many = med["dqaf-tui --jobs 1"], med["dqaf-tui (default jobs)"]
    print(f"ratio Forge / dqaf-tui (wall): {f / one:.2f}x in one process (target >= 5x), "
          f"{f / many:.2f}x with the default worker processes")
    print(f"ratio Forge / dqaf-tui (CPU, one process): "
          f"{cpu['forge quality'] / cpu['dqaf-tui --jobs 1']:.2f}x")
    if a.against:
        old = f"dqaf-tui@{a.against} --jobs 1"
        print(f"before ({a.against}): {f / med[old]:.1f}x (wall), "
              f"{cpu['forge quality'] / cpu[old]:.1f}x (CPU) in one process")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
