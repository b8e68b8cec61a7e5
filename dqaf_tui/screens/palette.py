"""The command palette's station commands: decide, undo, open the latest, filter, sort.

Each command runs the action of the same name on the screen the palette was opened
from, and is offered only when that screen would accept it now (its ``check_action``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from textual.command import DiscoveryHit, Hit, Hits, Provider

COMMANDS: tuple[tuple[str, str, str], ...] = (
    ("Accept episode", "accept", "Keep this episode for the dataset"),
    ("Redo episode", "redo", "Mark this episode to be recorded again (kept on disk)"),
    ("Undo last decision", "undo", "Take back the latest decision on this episode"),
    ("Open latest assessment", "open_latest", "Show the newest assessed episode"),
    ("Filter queue", "filter", "Show only episodes matching some words"),
    ("Sort queue", "sort", "Cycle the queue order: newest, oldest, id, score, state"),
    ("Next episode", "next", "Go to the next episode"),
    ("Previous episode", "previous", "Go to the previous episode"),
    ("Operator progress", "operator_progress",
     "Scores, rolling averages and recurring issues of the operator"),
)


class StationCommands(Provider):
    """Palette entries for the station's actions (see module docstring)."""

    def _available(self) -> list[tuple[str, str, str]]:
        out = []
        for title, action, help_text in COMMANDS:
            target = self.screen if hasattr(self.screen, f"action_{action}") else self.app
            if not hasattr(target, f"action_{action}"):
                continue
            if target.check_action(action, ()):
                out.append((title, action, help_text))
        return out

    def _runner(self, action: str) -> Callable[[], object]:
        target = self.screen if hasattr(self.screen, f"action_{action}") else self.app
        return partial(target.run_action, action)

    async def discover(self) -> Hits:
        for title, action, help_text in self._available():
            yield DiscoveryHit(title, self._runner(action), help=help_text)

    async def search(self, query: str) -> Hits:
        matcher = self.matcher(query)
        for title, action, help_text in self._available():
            score = matcher.match(title)
            if score > 0:
                yield Hit(score, matcher.highlight(title), self._runner(action),
                          help=help_text)
