"""The log file of the commands that have a state folder: ``<state folder>/dqaf.log``.

Every module logs through ``logging.getLogger(__name__)``: ``logger.exception`` where
an exception is caught and turned into a one-line message or event (so its traceback
is kept), ``logger.info`` for a few facts of a run's life (the command, the backends
chosen, the watcher's start and stop). Nothing is logged per frame or per event, so
the hot paths never reach a handler.

The commands ``watch``, ``report``, ``validate`` and ``export`` call
:func:`start_logging` once (through :func:`logging_to`) with their state folder
(``DIR/.dqaf`` or ``--state-dir``): records of level INFO and up from ``dqaf_tui``,
WARNING and up from the libraries, go to ``dqaf.log`` there, rotated at
:data:`MAX_BYTES` with :data:`BACKUPS` old files (``dqaf.log.1`` ...). Several
processes (a ``report`` beside a ``watch``) may append to the same file; each line
names its process. Rotation is decided per process, so around a rollover a few lines
may land in a backup out of order.

The log never reaches the terminal (the TUI owns it): the package's logger has a
``NullHandler`` (``dqaf_tui/__init__.py``), so without a file nothing is printed
either. When the file cannot be opened (a read-only folder, a full disk) the command
goes on without a log; ``warn``, if given, is told once why. A file that stops taking
lines later (the disk filled up) costs those lines, never a traceback on the terminal:
``warn`` is told once.
"""

from __future__ import annotations

import contextlib
import logging
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from logging.handlers import RotatingFileHandler
from pathlib import Path

LOG_NAME = "dqaf.log"
MAX_BYTES = 1_000_000
BACKUPS = 3
PACKAGE = "dqaf_tui"
FORMAT = "%(asctime)s %(process)d %(threadName)s %(levelname)s %(name)s: %(message)s"


class _StateLog(RotatingFileHandler):
    """The handler :func:`start_logging` installs (its class tells it from others').
    A record it cannot write is dropped; ``warn`` hears of the first one."""

    warn: Callable[[str], None] | None = None
    _failed = False

    def handleError(self, record: logging.LogRecord) -> None:
        if self._failed:
            return
        self._failed = True
        if self.warn is not None:
            reason = sys.exc_info()[1]
            self.warn(f"cannot write the log {self.baseFilename} ({reason}): "
                      "going on without it")


_saved_level: int | None = None


def _installed() -> list[_StateLog]:
    return [h for h in logging.getLogger().handlers if isinstance(h, _StateLog)]


def start_logging(state_dir: Path | str,
                  warn: Callable[[str], None] | None = None) -> Path | None:
    """Log to ``state_dir/dqaf.log`` (module docstring); returns the file, or None when
    it cannot be opened (then ``warn(reason)`` if given, and no file is logged to).

    Idempotent: called again for the same folder it keeps the handler it installed;
    for another folder it replaces it. The folder is created if missing. Undo with
    :func:`stop_logging`."""
    global _saved_level
    path = (Path(state_dir) / LOG_NAME).absolute()
    for h in _installed():
        if h.baseFilename == str(path):
            return path
    stop_logging()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handler = _StateLog(path, maxBytes=MAX_BYTES, backupCount=BACKUPS, encoding="utf-8")
    except OSError as exc:
        if warn is not None:
            warn(f"cannot write the log {path} ({exc.strerror or exc}): running without it")
        return None
    handler.warn = warn
    handler.setLevel(logging.INFO)
    handler.setFormatter(logging.Formatter(FORMAT))
    logging.getLogger().addHandler(handler)
    package = logging.getLogger(PACKAGE)
    _saved_level = package.level
    if package.getEffectiveLevel() > logging.INFO:
        package.setLevel(logging.INFO)
    return path


def stop_logging() -> None:
    """Remove and close the handler :func:`start_logging` installed, and give the
    package's logger back its level. Does nothing when none is installed."""
    global _saved_level
    for h in _installed():
        logging.getLogger().removeHandler(h)
        with contextlib.suppress(OSError):  # a full disk cannot flush what is left
            h.close()
    if _saved_level is not None:
        logging.getLogger(PACKAGE).setLevel(_saved_level)
        _saved_level = None


@contextmanager
def logging_to(state_dir: Path | str,
               warn: Callable[[str], None] | None = None) -> Iterator[Path | None]:
    """:func:`start_logging` for the ``with`` block, :func:`stop_logging` after it;
    yields the log file (None without one)."""
    path = start_logging(state_dir, warn)
    try:
        yield path
    finally:
        stop_logging()
