"""``dqaf-tui watch DIR``: the station's main job.

Watches the recordings tree, assesses each episode live and when it ends, and shows
the operator TUI. ``--headless`` runs the same engine without the UI and prints its
events as JSON lines on stdout (one object per event: ``event``, ``episode``, ``time``,
...). ``--exit-when-idle S`` (headless) stops once nothing has been recording or
analyzing for S seconds, for scripts and tests. A state folder that cannot be written
(a full disk) does not stop the watcher: it retries (an ``error`` event says so) and
catches up when space returns; assessments it had to give up on make the exit status 1
(they are assessed again at the next start).

A ``--task`` file that is missing or does not load (invalid TOML, an unknown key, ...)
is a usage error (exit status 2) before anything starts.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from pathlib import Path
from typing import TYPE_CHECKING

import orjson

from dqaf_tui import runtime
from dqaf_tui.commands.common import add_assessing_options, session_from_args
from dqaf_tui.commands.state_log import logged
from dqaf_tui.errors import UsageError

if TYPE_CHECKING:
    from dqaf_tui.events import Event
    from dqaf_tui.session import Session


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("watch", help="watch a recordings folder (the operator TUI)",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, metavar="DIR")
    p.add_argument("--state-dir", type=Path, metavar="DIR",
                   help="where the store lives (default: DIR/.dqaf)")
    p.add_argument("--headless", action="store_true", help="no UI: print events as JSON lines")
    p.add_argument("--quiet-seconds", type=float, default=5.0,
                   help="an unterminated episode quiet this long is aborted (default 5)")
    p.add_argument("--polling", action="store_true", help="poll instead of inotify")
    p.add_argument("--no-live", action="store_true", help="assess only after each episode")
    p.add_argument("--no-auto-open", action="store_true",
                   help="do not open new assessments automatically (TUI)")
    p.add_argument("--exit-when-idle", type=float, metavar="S",
                   help="headless: stop after S seconds with nothing to do")
    add_assessing_options(p)
    p.set_defaults(run=run)


@logged
def run(args: argparse.Namespace) -> int:
    if not args.dir.is_dir():
        raise UsageError(f"{args.dir}: not a folder")
    # a --task that does not load is refused now, as a missing one is (exit status 2)
    session = session_from_args(args, valid_task=True)
    if args.headless:
        return run_headless(args, session)
    from dqaf_tui.app import run_app

    runtime.check_interrupt()  # one that came while the app's modules loaded
    return run_app(args.dir, session, operator=args.operator, state_dir=args.state_dir,
                   auto_open=not args.no_auto_open)


def run_headless(args: argparse.Namespace, session: Session) -> int:
    from dqaf_tui.watch.engine import Engine

    out_lock = threading.Lock()

    def emit(event: Event) -> None:
        line = orjson.dumps(event.to_json(), option=orjson.OPT_SERIALIZE_NUMPY)
        with out_lock:
            sys.stdout.buffer.write(line + b"\n")
            sys.stdout.flush()

    engine = Engine(args.dir, session, state_dir=args.state_dir, on_event=emit,
                    quiet_seconds=args.quiet_seconds, live=not args.no_live,
                    use_polling=args.polling)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    if runtime.interrupted():  # came while starting, swallowed where Python only printed it
        stop.set()
    engine.start()
    idle_since: float | None = None
    try:
        while not stop.wait(0.2):
            if args.exit_when_idle is None:
                continue
            if engine.idle():
                idle_since = idle_since or time.monotonic()
                if time.monotonic() - idle_since >= args.exit_when_idle:
                    break
            else:
                idle_since = None
    finally:
        engine.stop()
    if engine.unstored:
        print(f"dqaf-tui: error: {len(engine.unstored)} assessment(s) could not be stored in "
              f"{engine.state_dir} (is its disk full?): they are assessed again at the next "
              "start", file=sys.stderr)
        return 1
    return 0
