"""The status line: the take being recorded, the operator and their decisions today
("ana · today ✓3 ↻1": 3 accepted, 1 redo; with no operator named, the station's), the
task, the watched folder and the backends.

It follows the app's ``status`` reactive (a :class:`StatusInfo`), so every screen's bar
shows the same thing without the screens passing it around.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import PurePath

from rich.text import Text
from textual.widget import Widget


@dataclass(frozen=True)
class StatusInfo:
    root: str = ""
    task: str = ""
    operator: str = ""
    backends: str = "starting…"
    accepted: int = 0
    redo: int = 0
    live: str = ""
    """The episode being recorded and its progress, when there is one."""


def short_path(path: str, keep: int = 1) -> str:
    """The last ``keep`` parts of ``path``, with an ellipsis when parts were dropped."""
    parts = PurePath(path).parts
    return path if len(parts) <= keep + 1 else "…/" + "/".join(parts[-keep:])


def status_text(info: StatusInfo) -> Text:
    text = Text(no_wrap=True, overflow="ellipsis")
    if info.live:
        text.append(f" ● {info.live} ", style="bold white on dark_red")
    text.append(f" {info.operator or 'no operator'}", style="bold")
    text.append(" · today", style="dim")
    text.append(f" ✓{info.accepted}", style="bold green")
    text.append(f" ↻{info.redo}", style="bold magenta")
    text.append(" │ ", style="dim")
    text.append(info.task or "task?")
    text.append(" │ ", style="dim")
    text.append(short_path(info.root))
    text.append(" │ ", style="dim")
    text.append(info.backends, style="cyan")
    return text


class StatusBar(Widget):
    """One line at the bottom of a screen, above the footer (see module docstring);
    of fixed height, so a change repaints it without a new layout."""

    DEFAULT_CSS = """
    StatusBar { height: 1; background: $panel; }
    """

    def __init__(self) -> None:
        super().__init__()
        self._text = Text()

    def on_mount(self) -> None:
        self.watch(self.app, "status", self._changed, init=True)

    def _changed(self, info: StatusInfo) -> None:
        self._text = status_text(info)
        self.refresh()

    def render(self) -> Text:
        return self._text
