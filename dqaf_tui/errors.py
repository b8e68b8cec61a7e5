"""Errors the program reports in words instead of tracebacks."""

from __future__ import annotations

from pathlib import Path


class DqafError(Exception):
    """Base of every error that is shown to the user as a message, not a traceback."""


class EpisodeReadError(DqafError):
    """An episode could not be read at all. Names the file and the reason."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class TaskFileError(DqafError):
    """The task file is missing, unreadable or invalid. Names the file and the key."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = Path(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class UsageError(DqafError):
    """The command line asks for something impossible (exit status 2)."""


class IncompatibleEpisodeError(DqafError):
    """A backend cannot process this episode (e.g. its arm joints are not those of
    the task's reference demonstrations); the assessment goes on without it."""
