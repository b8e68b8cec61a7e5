"""From the engine's threads to the UI thread: events become Textual messages.

The engine calls :meth:`EngineBridge.on_event` from its own threads (the file watcher,
the analysis worker). ``post_message`` is thread-safe, so every event is posted as an
:class:`EngineEvent` except live progress: a recorder writes frames at 30 Hz, and
the UI only needs the newest update per episode. Those are kept here and announced by
a single pending :class:`LiveTick`; the UI takes them all when it gets to it, so a busy
UI thread sees one message however many updates arrived meanwhile. After the engine's
``start()`` (whose start-up scan announces every episode found), :meth:`scanned` posts
an :class:`EngineScanned` behind them.
"""

from __future__ import annotations

import contextlib
import threading

from textual.message_pump import MessagePump

from dqaf_tui.events import Event, LiveUpdate
from dqaf_tui.screens.messages import EngineEvent, EngineScanned, LiveTick


class EngineBridge:
    """Posts engine events to ``target`` (the app), coalescing live updates."""

    def __init__(self, target: MessagePump) -> None:
        self._target = target
        self._lock = threading.Lock()
        self._live: dict[str, LiveUpdate] = {}
        self._tick_pending = False
        self._closed = False
        self.received = 0
        """Events received, live updates included (for diagnostics and benches)."""

    def on_event(self, event: Event) -> None:
        """The engine's callback; any thread."""
        with self._lock:
            if self._closed:
                return
            self.received += 1
            if isinstance(event, LiveUpdate) and event.episode is not None:
                self._live[event.episode] = event
                if self._tick_pending:
                    return
                self._tick_pending = True
                message: EngineEvent | LiveTick = LiveTick()
            else:
                message = EngineEvent(event)
        self._post(message)

    def scanned(self) -> None:
        """The engine's ``start()`` returned (call it from that thread): its start-up
        scan's events are posted, so an :class:`EngineScanned` posted now comes after
        them (one queue, first in first out)."""
        with self._lock:
            if self._closed:
                return
        self._post(EngineScanned())

    def take_live(self) -> dict[str, LiveUpdate]:
        """The newest live update per episode since the last call; re-arms the tick."""
        with self._lock:
            live, self._live = self._live, {}
            self._tick_pending = False
        return live

    def close(self) -> None:
        """Drop every later event (the UI is going away)."""
        with self._lock:
            self._closed = True
            self._live.clear()

    def _post(self, message: EngineEvent | EngineScanned | LiveTick) -> None:
        # RuntimeError: the event loop closed between the check above and the post;
        # the app is shutting down and nobody is left to show the event.
        with contextlib.suppress(RuntimeError):
            self._target.post_message(message)
