"""Regenerate the committed sample task folder ``sample_episodes/pick_can``.

    /work/venv/bin/python bench/make_samples.py [--out DIR] [--seed S]

Deterministic: the same seed writes byte-identical files. The folder holds the
simulated task's ``task.toml``, five clean expert demos (``experts/``; camera images
only in the reference demo, the others serve calibration), operator episodes that
are good or carry one defect each (every kind once) and ``labels.csv``.

Size: the recorder's indent-4 JSON alone is ~2.6 KB per frame, ~14 MB for these
episodes. To keep the folder small only the head camera (``color_0``) is written, at
JPEG quality 50 (640x480, as the recorder writes), and by default on every sixth
frame only (a 5 fps camera; the other frames record no image). ``--image-every 1``
writes every frame's image as the station does (about twice the size).
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
from pathlib import Path

from dqaf_tui.simulate import simulate

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_OUT = ROOT / "sample_episodes" / "pick_can"
OURS = {"task.toml", "labels.csv", "experts"}


def _clear(out: Path) -> None:
    """Remove a previous sample folder, refusing anything that does not look like one."""
    if not out.exists():
        return
    names = {p.name for p in out.iterdir()}
    strangers = {n for n in names if n not in OURS and not n.startswith("episode_")}
    if strangers:
        sys.exit(f"{out} holds files this script did not write ({sorted(strangers)[0]}, ...); "
                 "not touching it")
    shutil.rmtree(out)


def _finish_task(out: Path) -> None:
    """Name three expert references and calibrate the thresholds from the five experts,
    as a station would before its first session (``dqaf-tui calibrate``)."""
    from dqaf_tui.cli import main as cli

    task = out / "task.toml"
    text = task.read_text(encoding="utf-8")
    text = text.replace('episode = "experts/episode_0001"\n',
                        'episode = "experts/episode_0001"\nepisodes = ["experts/episode_0002", '
                        '"experts/episode_0003"]  # more references: steadier progress\n', 1)
    task.write_text(text, encoding="utf-8")
    cli(["calibrate", str(out / "experts"), "--task", str(task)])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--good", type=int, default=2)
    parser.add_argument("--jpeg-quality", type=int, default=50)
    parser.add_argument("--expert-images", choices=["all", "reference", "none"],
                        default="reference")
    parser.add_argument("--image-every", type=int, default=6, metavar="K",
                        help="images on every K-th frame only (smaller, 30/K fps camera)")
    parser.add_argument("--no-images", action="store_true")
    args = parser.parse_args(argv)
    _clear(args.out)
    simulate(args.out, n_good=args.good, n_bad=6, n_experts=5, seed=args.seed,
             images=not args.no_images, jpeg_quality=args.jpeg_quality,
             expert_images=args.expert_images, image_every=args.image_every, log=print)
    _finish_task(args.out)
    du = subprocess.run(["du", "-sh", str(args.out)], capture_output=True, text=True)
    print(du.stdout.strip())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
