"""``dqaf-tui doctor``: check the station (model server, models, folders).

Exit status 0 when the models can be used; 1 otherwise, in which case the message
says that the embedded backends (kinematic progress, template feedback) will be used.
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("doctor", help="check the model server, models and folders",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dirs", nargs="*", type=Path, metavar="DIR",
                   help="recordings folders to check (readable, state folder writable)")
    p.add_argument("--state-dir", type=Path, metavar="DIR")
    p.add_argument("--vlm-model", metavar="NAME")
    p.add_argument("--llm-model", metavar="NAME")
    p.add_argument("--ollama-host", metavar="HOST")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dqaf_tui.doctor import DoctorPaths, doctor

    state = args.state_dir or (args.dirs[0] / ".dqaf" if args.dirs else None)
    return doctor(args.ollama_host, args.vlm_model,  # None: llm.config reads $OLLAMA_HOST
                  args.llm_model, DoctorPaths(recordings=list(args.dirs), state=state))
