"""``dqaf-tui doctor``: check the station (model server, models, folders).

Exit status 0 when the station can work: the models are usable, or it works offline
(no model server answers, or ``--no-vlm``: the message names the embedded backends,
kinematic progress and template feedback, that will be used). 1 for a real problem: a
recordings folder that cannot be read, a state folder that cannot be written, or a
model server that answers but cannot serve a model stage (a model missing, no vision,
a failing round trip) when the models are wanted.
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
    p.add_argument("--no-vlm", action="store_true",
                   help="the station runs without models: their checks are informational")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from dqaf_tui.doctor import DoctorPaths, print_report, run_doctor

    state = args.state_dir or (args.dirs[0] / ".dqaf" if args.dirs else None)
    report = run_doctor(args.ollama_host, args.vlm_model,  # None: llm.config reads $OLLAMA_HOST
                        args.llm_model, DoctorPaths(recordings=list(args.dirs), state=state))
    print_report(report)
    if not report.paths_ok:
        return 1
    offline = any(c.name == "server" and not c.ok for c in report.checks)
    return 0 if report.models_ok or offline or args.no_vlm else 1
