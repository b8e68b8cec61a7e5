"""Toasts that leave are painted away: the screen is repainted once a toast has gone.

Textual (8.2.8) can leave a toast painted after it is gone. When the toasts outgrow the
screen, their rack scrolls; a scroll lays out only the visible widgets and leaves the
compositor's full map stale; the next removal then marks the regions of that stale
map for repainting, not those where the toasts are drawn. In a real terminal (tmux,
80x24, a dozen toasts) they stayed painted over the verdict and the status bar for
minutes, until something repainted those cells; Pilot, which reads the widget tree and
not the terminal, never sees it.

:class:`ToastSweeper` counts the toasts on the current screen a few times a second and
repaints the whole screen when there are fewer than at the last look: a few
milliseconds for each toast that goes, nothing otherwise.
"""

from __future__ import annotations

from typing import Any

from textual.app import App, ScreenStackError
from textual.css.query import NoMatches
from textual.screen import Screen

SWEEP_SECONDS = 0.25


class ToastSweeper:
    """Repaints ``app``'s current screen after a toast left it (module docstring)."""

    def __init__(self, app: App[Any], every_s: float = SWEEP_SECONDS) -> None:
        self._app = app
        self._screen: Screen[object] | None = None
        self._toasts = 0
        self.repaints = 0
        """Screens repainted so far (for tests)."""
        app.set_interval(every_s, self.sweep, name="toast-sweeper")

    @staticmethod
    def toasts_on(screen: Screen[object]) -> int:
        """How many toasts ``screen``'s rack holds now (0 without a rack)."""
        try:
            rack = screen.query_children("ToastRack").first()
        except NoMatches:
            return 0
        return len(rack.children)

    def sweep(self) -> None:
        """Look once: repaint the screen if a toast left it since the last look."""
        try:
            screen = self._app.screen
        except ScreenStackError:  # no screen yet, or the app is closing: nothing to paint
            return
        n = self.toasts_on(screen)
        if screen is self._screen and n < self._toasts:
            self.repaints += 1
            screen.refresh()
        self._screen, self._toasts = screen, n
