"""``@logged``: a command that has a state folder logs there while it runs.

For the commands whose arguments hold ``dir`` and ``state_dir`` (``watch``, ``report``,
``validate``, ``export``): the log is ``dqaf.log`` in ``--state-dir``, else in
``DIR/.dqaf`` (:mod:`dqaf_tui.logs`), open for the command's whole run, with its start,
its end and anything that escapes it. A ``DIR`` that does not exist (or is not a folder
while no ``--state-dir`` is given) gets no log: the command refuses it itself, and no
state folder may be made for it. A log that cannot be opened is said once on stderr,
except under the TUI (``watch`` without ``--headless``), which owns the terminal.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import logging
import sys
from collections.abc import Callable
from contextlib import AbstractContextManager
from pathlib import Path

from dqaf_tui.errors import DqafError
from dqaf_tui.logs import logging_to
from dqaf_tui.store import default_state_dir

logger = logging.getLogger(__name__)

Run = Callable[[argparse.Namespace], int]


def _warn(message: str) -> None:
    print(f"dqaf-tui: warning: {message}", file=sys.stderr)


def state_log(args: argparse.Namespace) -> AbstractContextManager[Path | None]:
    """The log of the command ``args`` describe (module docstring), as a context."""
    root, state_dir = Path(args.dir), getattr(args, "state_dir", None)
    if not root.exists() or (state_dir is None and not root.is_dir()):
        return contextlib.nullcontext()
    tui = hasattr(args, "headless") and not args.headless
    return logging_to(state_dir if state_dir is not None else default_state_dir(root),
                      warn=None if tui else _warn)


def logged(run: Run) -> Run:
    """Decorate a command's ``run`` to log to its state folder (module docstring)."""
    name = run.__module__.rsplit(".", 1)[-1]

    @functools.wraps(run)
    def logged_run(args: argparse.Namespace) -> int:
        with state_log(args):
            logger.info("dqaf-tui %s %s: started", name, args.dir)
            try:
                status = run(args)
            except DqafError as e:  # the command line prints it in one line
                logger.warning("dqaf-tui %s: %s", name, e)
                raise
            except Exception:
                logger.exception("dqaf-tui %s: failed", name)
                raise
            logger.info("dqaf-tui %s: finished (exit status %s)", name, status)
            return status

    return logged_run
