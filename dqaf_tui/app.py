"""The operator TUI (``dqaf-tui watch DIR``): the queue, the live recording, each episode.

The app owns the engine (watcher and analysis, on their own threads) and the queue
model; screens display the model and forward keys here. Engine events arrive through
the :class:`~dqaf_tui.screens.bridge.EngineBridge` as messages on the UI thread. The
store is read and written off the UI thread (``asyncio.to_thread``), one refresh at a
time so newer reads are never overtaken by older ones, and decisions in the order the
operator made them.

What the engine's start-up scan found (:class:`~dqaf_tui.watch.backlog.Backlog`) is
assessed without opening or announcing each episode: one notice says when all of it is.
Only takes recorded while watching open by themselves (or, when the operator is busy,
are announced with the key that opens them). The operator prompt can be left with
escape: the station then runs without an operator and asks at the first decision.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import threading
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, ClassVar

from textual import work
from textual.app import App
from textual.reactive import reactive
from textual.screen import ModalScreen, Screen
from textual.worker import Worker, WorkerState

from dqaf_tui import keymap as k
from dqaf_tui import runtime
from dqaf_tui.errors import DqafError
from dqaf_tui.screens.bridge import EngineBridge
from dqaf_tui.screens.dialogs import (
    DECISION_HINT,
    START_HINT,
    OperatorPrompt,
    RedoReasonPrompt,
)
from dqaf_tui.screens.episode import EpisodeScreen
from dqaf_tui.screens.help import HelpScreen, key_rows
from dqaf_tui.screens.messages import (
    EngineEvent,
    EngineScanned,
    LiveChanged,
    LiveTick,
    RowsChanged,
)
from dqaf_tui.screens.palette import StationCommands
from dqaf_tui.screens.queue import QueueScreen
from dqaf_tui.screens.startup import Started, decision_counts, open_engine
from dqaf_tui.screens.station import DetailReader, EpisodeDetail
from dqaf_tui.screens.toasts import ToastSweeper
from dqaf_tui.session import Session
from dqaf_tui.watch.backlog import Backlog
from dqaf_tui.watch.engine_api import EngineFactory, StationEngine
from dqaf_tui.watch.queue_model import QueueModel, load_rows
from dqaf_tui.widgets.frame_view import warm_up
from dqaf_tui.widgets.status_bar import StatusInfo

DONE = {"accept": "accepted", "redo": "marked for redo (kept on disk)", "undo": "undone"}

logger = logging.getLogger(__name__)


class DqafApp(App[int]):
    """The operator station (see module docstring)."""

    CSS_PATH = "app.tcss"
    TITLE = "dqaf-tui"
    BINDINGS: ClassVar = [
        k.binding(k.HELP, "help", "Help"),
        k.binding(k.QUIT, "quit", "Quit"),
        k.binding(k.PALETTE, "command_palette", "Commands", show=False, priority=True),
        # on every full screen: the key the "is assessed" notice offers
        k.binding(k.OPEN_LATEST, "open_latest", "Latest", show=False),
    ]
    COMMANDS = App.COMMANDS | {StationCommands}
    HORIZONTAL_BREAKPOINTS = [(0, "-narrow"), (110, "-wide")]  # noqa: RUF012 (Textual's)

    status: reactive[StatusInfo] = reactive(StatusInfo)

    def __init__(self, root: Path, session: Session, operator: str | None = None,
                 state_dir: Path | None = None, auto_open: bool = True,
                 engine_factory: EngineFactory | None = None,
                 keys: k.LoadedKeymap | None = None) -> None:
        super().__init__()
        self.root, self.session, self.state_dir = Path(root), session, state_dir
        self.operator = operator or session.operator
        self.auto_open = auto_open
        self._factory = engine_factory
        self._keys = keys
        self.keys_in_use = dict(k.DEFAULT_KEYS)
        self.engine: StationEngine | None = None
        self.bridge = EngineBridge(self)
        self.model = QueueModel()
        self.backlog = Backlog()
        self.plan: list[str] = []
        self._dirty: set[str] = set()
        self._refreshing = False
        self._to_open: set[str] = set()
        self._after_dialog: set[str] = set()  # assessed while a dialog was open
        self._notices: dict[tuple[str, str], float] = {}  # shown until (monotonic)
        self._shown: dict[str, int] = {}
        self._details = DetailReader()
        self._decide_lock = asyncio.Lock()
        self._stopped = threading.Event()

    def get_default_screen(self) -> Screen[Any]:
        return QueueScreen()

    def on_mount(self) -> None:
        loaded = self._keys if self._keys is not None else k.load_keymap()
        self.set_keymap(loaded.keys)
        self.keys_in_use = {**k.DEFAULT_KEYS, **loaded.keys}
        for problem in loaded.problems:
            self.notify(problem, title="key bindings", severity="warning", timeout=10)
        self.status = StatusInfo(root=str(self.root), operator=self.operator or "")
        self.toast_sweeper = ToastSweeper(self)
        self.screen_change_signal.subscribe(self, self._screen_changed)
        self._start_engine()  # watching starts at once, also while the name is asked
        if not self.operator:
            self.push_screen(OperatorPrompt(), self._operator_given)

    def _operator_given(self, name: str | None) -> None:
        """The start-up prompt's answer: None (escape) watches without an operator
        (episodes and assessments need none; the first decision asks for the name)."""
        self._set_operator(name)
        if name is not None:
            self._recount()

    def _recount(self) -> None:
        """Today's decision counts of the operator now at the station."""
        engine = self.engine
        if engine is None:  # _engine_ready counts them
            return

        self.run_worker(self._count_decisions(engine), group="refresh", exit_on_error=False)

    async def _count_decisions(self, engine: StationEngine) -> None:
        self._set_status(**await asyncio.to_thread(decision_counts, engine.store,
                                                   self.operator))

    def _set_operator(self, name: str | None) -> None:
        self.operator = name
        self.session.operator = name
        self._set_status(operator=name or "")

    def _named_for_decision(self, name: str | None, key: str, action: str) -> None:
        if name is None:
            self.notify(f"no operator name, so no decision on {key}", timeout=3)
            return
        self._set_operator(name)
        self._refresh({key})  # today's counts are this operator's
        self.decide(key, action)

    def _set_status(self, **changes: Any) -> None:
        self.status = StatusInfo(**{**self.status.__dict__, **changes})

    # ---- the engine -------------------------------------------------------------

    @work(thread=True, group="engine", exit_on_error=False)
    def _start_engine(self) -> None:
        try:
            started = open_engine(self._factory, self.root, self.session, self.state_dir,
                                  self.bridge.on_event, self.operator)
            self.call_from_thread(self._engine_ready, started)
            started.engine.start()
            self.bridge.scanned()  # behind the events of the start-up scan
        except Exception as exc:  # no store, no folder, no engine: say so, do not crash
            logger.exception("cannot watch %s", self.root)
            self.call_from_thread(self._engine_failed, str(exc))
            return
        with contextlib.suppress(ImportError):  # no frames then; the frame view says so
            warm_up()

    def _engine_ready(self, started: Started) -> None:
        self.engine, self.plan = started.engine, started.plan
        self.model.load(started.rows.values())
        for problem in started.problems:
            self.notify(problem, title="task", severity="error", timeout=15)
        self._set_status(task=started.task, **started.counts,
                         backends=started.engine.backends_status)
        if self.operator != started.operator:  # named while the engine was being built
            self._recount()
        if started.last_operator and isinstance(self.screen, OperatorPrompt) \
                and self.screen.hint == START_HINT:  # not the prompt of a decision
            self.screen.suggest(started.last_operator)
        self._broadcast(RowsChanged(frozenset(started.rows)))
        # What start-up built (Textual, the models, the rows) lives as long as the app:
        # out of the collector's full passes (dqaf_tui.runtime), until run_app returns.
        runtime.freeze_heap()

    def _engine_failed(self, message: str) -> None:
        self._set_status(backends="engine stopped")
        self.notify(message, title="cannot watch", severity="error", timeout=30)

    def _broadcast(self, message: RowsChanged | LiveChanged) -> None:
        """Tell every screen in the stack (each gets its own copy of the message)."""
        for screen in self.screen_stack:
            screen.post_message(replace(message))

    def on_engine_event(self, message: EngineEvent) -> None:
        self.backlog.apply(message.event)
        self._tell_backlog()
        done = self.model.apply(message.event)
        if done.backends is not None:
            status = (self.engine.backends_status if self.engine else "") or done.backends
            self._set_status(backends=str(status))
        # A live alert is listed by the live panel: a toast only where that is not shown
        shown = done.live_only and isinstance(self.screen, QueueScreen)
        if done.notice is not None and not shown and self.backlog.announces_itself(done.key):
            self._notice(*done.notice)
        if done.key is None:
            return
        if done.live_only:
            self._broadcast(LiveChanged(frozenset({done.key})))
            return
        if done.assessed and self.auto_open and self.backlog.opens_by_itself(done.key):
            self._to_open.add(done.key)
        self._broadcast(RowsChanged(frozenset({done.key})))
        self._refresh({done.key})
        self._set_live_status()

    def _notice(self, text: str, title: str, severity: str) -> None:
        """An engine notice, unless the same one is still on screen (an error of the
        whole engine, e.g. a bad task file beside the recordings, comes once per
        episode)."""
        timeout = 8 if severity == "information" else 15
        now = time.monotonic()
        if self._notices.get((title, text), 0.0) > now:
            return
        self._notices = {n: end for n, end in self._notices.items() if end > now}
        self._notices[(title, text)] = now + timeout
        self.notify(text, title=title, severity=severity,  # type: ignore[arg-type]
                    timeout=timeout)

    def on_engine_scanned(self, message: EngineScanned) -> None:
        self.backlog.scanned()
        self._tell_backlog()

    def _tell_backlog(self) -> None:
        """Once the start-up backlog is settled, one notice for all of it (its episodes
        neither open by themselves nor announce themselves one by one)."""
        summary = self.backlog.summary()
        if summary is not None:
            keys = "/".join(self._key(b) for b in (k.NEXT, k.PREVIOUS))
            self.notify(f"{summary}: {keys} to step, {self._key(k.OPEN)} to open",
                        severity="warning" if self.backlog.failures else "information",
                        timeout=8)

    def _key(self, binding_id: str) -> str:
        """The first key bound to ``binding_id`` now (after remapping), by its name."""
        return self.keys_in_use[binding_id].split(",")[0].strip()

    def on_live_tick(self, message: LiveTick) -> None:
        live = self.bridge.take_live()
        unknown = self.model.add_live(live)
        self._set_live_status()
        if unknown:
            self._broadcast(RowsChanged(frozenset(unknown)))
            self._refresh(unknown)
        self._broadcast(LiveChanged(frozenset(live)))

    def _set_live_status(self) -> None:
        key = self.model.recording()
        text = ""
        if key is not None:
            u = self.model.live[key]
            text = f"{key} {u.duration_s:.0f}s" + ("" if u.progress is None
                                                    else f" {u.progress:.0f}%")
        if text != self.status.live:
            self._set_status(live=text)

    # ---- reading the store ------------------------------------------------------

    def _refresh(self, keys: set[str]) -> None:
        self._dirty |= keys
        if not self._refreshing and self.engine is not None:
            self._refreshing = True
            self.run_worker(self._refresh_loop(), group="refresh", exit_on_error=False)

    async def _refresh_loop(self) -> None:
        engine = self.engine
        if engine is None:  # _refresh starts this loop only once the engine is there
            return
        try:
            while self._dirty:
                keys, self._dirty = self._dirty, set()
                rows = await asyncio.to_thread(load_rows, engine.store, keys)
                for row in rows.values():
                    self.model.put(row)
                await self._count_decisions(engine)
                self._broadcast(RowsChanged(frozenset(keys)))
                for key in sorted(self._to_open & {r.key for r in rows.values() if r.assessed}):
                    self._to_open.discard(key)
                    self._auto_open(key)
        finally:
            self._refreshing = False

    async def load_detail(self, key: str) -> EpisodeDetail | None:
        if self.engine is None:
            return None
        return await asyncio.to_thread(self._details.read, self.engine.store, key)

    def detail_now(self, key: str) -> EpisodeDetail | None:
        """``key``'s detail from the queue model (see :class:`Station`)."""
        row = self.model.rows.get(key)
        return None if row is None else self._details.detail(row)

    # ---- navigation -------------------------------------------------------------

    def open_episode(self, key: str) -> None:
        """Show ``key``: in place on the episode screen, else on one pushed over the
        full screen shown (the queue, the progress view); never over a dialog."""
        screen = self.screen
        if isinstance(screen, EpisodeScreen):
            screen.show_key(key)
        elif not isinstance(screen, ModalScreen):
            self.push_screen(EpisodeScreen(key))

    def open_latest(self) -> None:
        key = self.model.latest_assessed()
        if key is None:
            self.notify("no assessed episode yet", timeout=3)
        else:
            self.open_episode(key)

    def action_open_latest(self) -> None:
        self.open_latest()

    def _auto_open(self, key: str) -> None:
        """Open the fresh assessment of a take recorded while watching (the start-up
        backlog never comes here) unless the operator is busy. While a dialog is open
        it waits for the dialog to close; on an undecided episode, or on another view
        than the queue, a notice says it is ready and which key opens it (bound on
        every full screen)."""
        screen = self.screen
        if isinstance(screen, ModalScreen):
            self._after_dialog.add(key)
            return
        busy = not isinstance(screen, QueueScreen | EpisodeScreen) or (
            isinstance(screen, EpisodeScreen) and screen.key != key
            and screen.detail is not None and screen.detail.assessment is not None
            and not screen.detail.row.decision)
        if busy:
            self.notify(f"{key} is assessed: {self._key(k.OPEN_LATEST)} opens it",
                        timeout=5)
        else:
            self.open_episode(key)

    def _screen_changed(self, screen: Screen[Any]) -> None:
        """A dialog closed: what was assessed meanwhile opens (or is announced) now."""
        if self._after_dialog and not isinstance(screen, ModalScreen):
            keys, self._after_dialog = sorted(self._after_dialog), set()
            for key in keys:
                self._auto_open(key)

    def feedback_displayed(self, key: str, assessment_id: int) -> None:
        self._shown[key] = assessment_id

    def action_help(self) -> None:
        if not isinstance(self.screen, ModalScreen):
            self.push_screen(HelpScreen(self.screen.TITLE or "", key_rows(self.screen)))

    # ---- decisions --------------------------------------------------------------

    def decide(self, key: str, action: str) -> None:
        """Record ``action`` on ``key``, on the assessment on screen now (a provisional
        one while the models' final one is pending), even if the final one arrives
        while the redo dialog is open."""
        seen = getattr(self.model.rows.get(key), "assessment_id", None)
        if self.engine is None:
            self.notify("not ready: the engine has not started", severity="warning")
        elif not self.operator:  # escape left the prompt at start: a decision needs a name
            self.push_screen(OperatorPrompt(DECISION_HINT),
                             lambda name: self._named_for_decision(name, key, action))
        elif action == "accept" and not getattr(self.model.rows.get(key), "assessed", False):
            self.notify(f"{key} has no assessment, so it cannot be accepted: "
                        f"{self.keys_in_use[k.REDO]} marks it for redo",
                        title=f"accept {key}", severity="warning")
        elif action == "redo":
            self.push_screen(RedoReasonPrompt(key),
                             lambda reason: self._redo_with(key, reason, seen))
        else:
            self._record(key, action, seen)

    def _redo_with(self, key: str, reason: str | None, seen: int | None) -> None:
        """The redo dialog's answer: None (escape) records nothing; "" is no reason."""
        if reason is not None:
            self._record(key, "redo", seen, reason or None)

    @work(group="decide", exit_on_error=False)
    async def _record(self, key: str, action: str, seen: int | None,
                      reason: str | None = None) -> None:
        shown = seen is not None and self._shown.get(key) == seen
        engine, operator = self.engine, self.operator
        if engine is None or operator is None:  # decide() checked both before the dialog
            return
        async with self._decide_lock:
            try:
                await asyncio.to_thread(engine.decide, key, action, operator,
                                        reason=reason, feedback_shown=shown,
                                        assessment_id=seen)
            except Exception as exc:  # nothing to undo, a store error: tell, never crash
                logger.warning("%s %s: %s", action, key, exc,
                               exc_info=not isinstance(exc, DqafError))  # a bug: its trace
                self.notify(str(exc), title=f"{action} {key}", severity="warning")
                return
        self.notify(f"{key} {DONE.get(action, action)}", timeout=3)
        self._refresh({key})

    def on_worker_state_changed(self, event: Worker.StateChanged) -> None:
        """A worker of the app raised: ``exit_on_error=False`` keeps the station up and
        says nothing, so its traceback goes to the log."""
        if event.state is WorkerState.ERROR:
            logger.error("worker %s failed", event.worker.name, exc_info=event.worker.error)

    # ---- shutting down ----------------------------------------------------------

    async def action_quit(self) -> None:
        await asyncio.to_thread(self._stop_engine)
        self.exit(0)

    def _stop_engine(self) -> None:
        self.bridge.close()
        if self.engine is not None and not self._stopped.is_set():
            self._stopped.set()
            self.engine.stop()

    def on_unmount(self) -> None:
        self._stop_engine()


def run_app(root: Path, session: Session, operator: str | None, state_dir: Path | None,
            auto_open: bool = True, engine_factory: EngineFactory | None = None) -> int:
    """Run the operator TUI on the recordings under ``root`` until the operator quits.

    ``engine_factory`` builds the engine (default: ``dqaf_tui.watch.engine.Engine``)
    with the engine's constructor arguments. Runs in :func:`dqaf_tui.runtime.tui_runtime`
    (the UI's switch interval; the heap frozen once the engine has started). Returns
    the exit status."""
    app = DqafApp(root, session, operator, state_dir, auto_open, engine_factory)
    with runtime.tui_runtime():
        app.run()
    return app.return_code if app.return_code is not None else 0
