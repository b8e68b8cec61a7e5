"""The footer of every screen: Textual's ``Footer``, rebuilt only when its keys change.

The stock footer answers every bindings signal of its screen (a focus change, a screen
resumed, ``refresh_bindings()`` after a decision or a cursor move) by removing and
mounting one widget per key, which costs tens of milliseconds, once per signal. This
one compares what it would show with what it shows: the same keys with other keys
enabled only dim or undim the keys concerned; the same keys, the same states do
nothing; only a different set of keys (another screen's, a remapped key) recomposes.
Signals arriving before the footer got round to the last one are merged.

It leans on Textual's private ``FooterKey`` and its ``_disabled``: Textual is pinned
exactly for it (``pyproject.toml``), and ``tests/tui/test_key_footer.py`` checks that it
shows the same keys in the same states as the stock ``Footer`` would.
"""

from __future__ import annotations

from textual import events
from textual.screen import Screen
from textual.widgets import Footer
from textual.widgets._footer import FooterKey

COMPACT_BELOW = 100
"""Below this width the footer uses Textual's compact style."""

Shown = tuple[tuple[str, str, str, str, str], ...]
"""(key, key display, description, action, tooltip) of each key the footer shows."""


class KeyFooter(Footer):
    """A :class:`~textual.widgets.Footer` that recomposes only when the keys it shows
    change (see module docstring); it looks and behaves like the stock one."""

    def __init__(self) -> None:
        super().__init__()
        self._shown: Shown | None = None
        self._pending = False

    def on_resize(self, event: events.Resize) -> None:
        """Compact (less space around each key) under :data:`COMPACT_BELOW` columns, so
        that every key of a screen fits an 80-column terminal."""
        self.compact = event.size.width < COMPACT_BELOW

    def bindings_changed(self, screen: Screen[object]) -> None:
        """The screen's bindings may have changed. Keys that only changed state are
        dimmed or undimmed now (so the next frame shows them right); anything else is
        looked at after the next refresh, once however many signals come meanwhile."""
        self._bindings_ready = True
        if not screen.app.app_focus or not self.is_attached or screen is not self.screen:
            return
        if self._shown is not None:
            shown, enabled = self.shown_keys()
            if shown == self._shown:
                self._set_enabled(enabled)
                return
        if not self._pending:
            self._pending = True
            self.call_after_refresh(self._update)

    def shown_keys(self) -> tuple[Shown, dict[str, bool]]:
        """What the footer would show now: its keys, and whether each (by key) is
        enabled. Mirrors ``Footer.compose``: shown bindings, one per action, then the
        command palette's."""
        app = self.app
        active = self.screen.active_bindings
        first: dict[str, tuple[str, str, str, str, str]] = {}
        enabled: dict[str, bool] = {}
        for _node, binding, is_enabled, tooltip in active.values():
            if binding.show and binding.action not in first:
                first[binding.action] = (binding.key, app.get_key_display(binding),
                                         binding.description, binding.action, tooltip)
                enabled[binding.key] = is_enabled
        keys = list(first.values())
        palette = active.get(app.COMMAND_PALETTE_BINDING)
        if self.show_command_palette and app.ENABLE_COMMAND_PALETTE and palette:
            _node, binding, is_enabled, _tooltip = palette
            keys.append((binding.key, app.get_key_display(binding), binding.description,
                         binding.action, binding.tooltip or binding.description))
            enabled[binding.key] = is_enabled
        return tuple(keys), enabled

    async def _update(self) -> None:
        self._pending = False
        if not self.is_attached:
            return
        shown, enabled = self.shown_keys()
        if shown != self._shown:
            self._shown = shown
            await self.recompose()
        else:
            self._set_enabled(enabled)

    def _set_enabled(self, enabled: dict[str, bool]) -> None:
        """Dim the keys that are disabled and only those (by key)."""
        for key in self.query(FooterKey):
            on = enabled.get(key.key, True)
            if key.has_class("-disabled") == on:
                # FooterKey keeps its state in ``_disabled`` (a click on a disabled key
                # rings the bell instead of pressing it) and shows it by this class.
                key._disabled = not on
                key.set_class(not on, "-disabled")
