"""The ``simulate`` command: arguments and the run, for the program's command line.

    dqaf-tui simulate OUT [--task TASK.toml] [--realtime] [--episodes N] [--bad N]
                          [--experts N] [--defect KIND[:START-END] ...] [--seed S]
                          [--fps F] [--duration S] [--no-images] ...

Bad arguments print one line on stderr and give exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from dqaf_tui.errors import DqafError
from dqaf_tui.robots import HandType
from dqaf_tui.simulate.defects import Defect, DefectKind, parse_defect
from dqaf_tui.simulate.render import CAMERAS, HEAD, LEFT_WRIST, RIGHT_WRIST
from dqaf_tui.simulate.scenario import SpecError

PROG = "dqaf-tui simulate"
_HANDS = [h.value for h in HandType if h is not HandType.GENERIC]


def _defect(text: str) -> Defect:
    try:
        return parse_defect(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``simulate`` options to ``parser`` (a subcommand's parser)."""
    kinds = ", ".join(k.value for k in DefectKind)
    parser.add_argument("out", type=Path, metavar="OUT",
                        help="task folder to write (created; must not hold these episodes)")
    parser.add_argument("--task", type=Path, metavar="TASK.toml",
                        help="use this task's text and robot; no task.toml is written")
    parser.add_argument("--realtime", action="store_true",
                        help="record the operator episodes at the recording rate (live demo)")
    parser.add_argument("--episodes", type=int, default=8, metavar="N",
                        help="operator episodes (default 8)")
    parser.add_argument("--bad", type=int, default=None, metavar="N",
                        help="how many of them are flawed (default: half; all with --defect)")
    parser.add_argument("--experts", type=int, default=5, metavar="N",
                        help="clean expert demos under experts/ (default 5)")
    parser.add_argument("--defect", type=_defect, action="append", default=[],
                        metavar="KIND[:START-END]",
                        help=f"put this defect in every flawed episode ({kinds}); "
                             "times in seconds, omitted: a typical window; repeatable")
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--fps", type=float, default=30.0, help="recording rate (default 30)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="seconds of the clean motion (default: the operator's own pace)")
    parser.add_argument("--no-images", action="store_true", help="write no camera images")
    parser.add_argument("--wrist-cams", action="store_true",
                        help=f"also write the wrist cameras ({LEFT_WRIST}, {RIGHT_WRIST})")
    parser.add_argument("--hand", choices=_HANDS, default=None,
                        help="hand type (default: the task's robot, else inspire)")
    parser.add_argument("--style", choices=["incremental", "at_once"], default="incremental",
                        help="recorder version: incremental (v1.3+) or at_once (older)")
    parser.add_argument("--keys", choices=["ee", "avp"], default="ee",
                        help="end-effector keys: ee (left_ee) or avp (left_hand, older)")
    parser.add_argument("--jpeg-quality", type=int, default=50, metavar="Q",
                        help="JPEG quality 1-100 (default 50)")
    parser.add_argument("--gap", type=float, default=2.0, metavar="S",
                        help="with --realtime: seconds between episodes (default 2)")


def _fail(message: str) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return 2


def _check(args: argparse.Namespace) -> str | None:
    """The first problem with the arguments, in words, or None."""
    if args.episodes < 0 or args.experts < 0:
        return "--episodes and --experts must be >= 0"
    if args.bad is not None and not 0 <= args.bad <= args.episodes:
        return f"--bad must be between 0 and --episodes ({args.episodes})"
    if args.episodes + args.experts == 0:
        return "nothing to simulate: --episodes and --experts are both 0"
    if not (1.0 <= args.fps <= 500.0):
        return "--fps must be between 1 and 500"
    if args.duration is not None and not (0.5 <= args.duration <= 3600.0):
        return "--duration must be between 0.5 and 3600 seconds"
    if not 1 <= args.jpeg_quality <= 100:
        return "--jpeg-quality must be between 1 and 100"
    if args.gap < 0:
        return "--gap must be >= 0"
    if args.out.exists() and not args.out.is_dir():
        return f"{args.out} exists and is not a folder"
    return None


def run(args: argparse.Namespace) -> int:
    """Run ``simulate`` with parsed arguments; returns the exit status (0 ok, 2 usage)."""
    from dqaf_tui.simulate.batch import simulate
    from dqaf_tui.task import load_task

    problem = _check(args)
    if problem:
        return _fail(problem)
    try:
        task = load_task(args.task) if args.task is not None else None
    except DqafError as e:
        return _fail(str(e))
    defects = tuple(args.defect)
    n_bad = args.bad if args.bad is not None else (args.episodes if defects
                                                   else args.episodes // 2)
    cameras: tuple[str, ...] = CAMERAS if args.wrist_cams else (HEAD,)

    def log(line: str) -> None:
        print(line, file=sys.stderr, flush=True)

    try:
        result = simulate(args.out, n_good=args.episodes - n_bad, n_bad=n_bad,
                          n_experts=args.experts, seed=args.seed, realtime=args.realtime,
                          fps=args.fps, duration=args.duration, images=not args.no_images,
                          defects=defects, task=task,
                          hand=HandType(args.hand) if args.hand else None, cameras=cameras,
                          jpeg_quality=args.jpeg_quality, style=args.style, keys=args.keys,
                          gap=args.gap, log=log)
    except (SpecError, FileExistsError) as e:
        return _fail(str(e))
    except OSError as e:
        return _fail(f"cannot write {args.out}: {e.strerror or e}")
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    where = f"; task file {result.task_file}" if result.task_file else ""
    log(f"wrote {len(result.episodes)} episodes to {result.out}{where}; "
        f"labels {result.labels_file}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m dqaf_tui.simulate OUT ...``."""
    parser = argparse.ArgumentParser(prog=PROG, description="Write synthetic G1 episodes.")
    add_arguments(parser)
    return run(parser.parse_args(argv))
