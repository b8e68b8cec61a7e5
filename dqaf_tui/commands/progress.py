"""Progress and warnings on stderr: a rich progress line on a terminal, plain lines else."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from rich.progress import Progress, TaskID


class ProgressReporter:
    """Counts assessed episodes; warnings always go to stderr."""

    def __init__(self, enabled: bool) -> None:
        self.enabled = enabled
        self.count = 0
        self._progress: Progress | None = None
        self._task: TaskID | None = None

    def __enter__(self) -> ProgressReporter:
        if self.enabled:
            from rich.console import Console
            from rich.progress import Progress, SpinnerColumn, TextColumn, TimeElapsedColumn

            progress = Progress(SpinnerColumn(), TextColumn("{task.description}"),
                                TimeElapsedColumn(), console=Console(stderr=True),
                                transient=True)
            progress.start()
            self._progress, self._task = progress, progress.add_task("assessing", total=None)
        return self

    def advance(self, ident: str) -> None:
        self.count += 1
        if self._progress is not None and self._task is not None:
            self._progress.update(self._task, description=f"assessed {self.count}: {ident}")

    def warn(self, message: str) -> None:
        if self._progress is not None:
            self._progress.console.print(f"[yellow]warning[/]: {message}", highlight=False)
        else:
            print(f"warning: {message}", file=sys.stderr)

    def __exit__(self, et: type[BaseException] | None, e: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._progress is not None:
            self._progress.stop()
