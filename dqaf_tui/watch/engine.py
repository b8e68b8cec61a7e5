"""The watch engine: recordings tree -> trackers -> live and final assessment -> store -> events.

Threads:

- the file-system observer (watchdog; inotify where available, else polling) only
  marks changed episode folders dirty, so a burst of events costs one tick;
- the *loop* thread ticks every episode that is not finished (every ``tick_seconds``
  or as soon as a change is signalled), feeds new frames to its live assessment, and
  queues finished episodes for analysis; a slow full re-scan every ``rescan_seconds``
  catches anything the observer missed;
- two *worker* threads assess finished episodes and store the results
  (``watch.work_queue``): one the takes recorded while watching, the other the
  backlog (what the start-up scan found finished): with model stages, first each
  backlog take's embedded assessment (provisional), then, while no take is being
  recorded or finished, its model assessment. The operator's take is never behind the
  backlog;
- a small pool computes live semantic updates (model calls never hold the loop).

At start-up every episode is fingerprinted: an unchanged, already assessed episode is
never analyzed twice; episodes left ``analyzing`` by a crash are resumed. An episode
to assess is ``discovered`` (queued) until its tracker's first look says whether it is
still ``recording`` or already ended (``complete``, ``aborted``): a finished recording
found at start-up is never reported as recording. One bad
episode never stops the others: its failure is stored and reported as an event, and
logged with its traceback (``dqaf_tui.logs``). Recordings are only read.

A take recorded while watching gets two assessments when model stages are in use: the
*provisional* one the moment its last frame is read, then the *final* one
(``watch.provisional``); both are stored, each announced by an ``Assessed`` event
(``provisional`` True, then False). The episode stays ``analyzing`` in the store until
the final one is stored, so a crash in between analyses it again at the next start.

The store failing a write (``database or disk is full``, a lock held too long) never
stops the threads: state changes are written best-effort, and an assessment's write is
retried with backoff (0.5 s doubling to 10 s) for up to ``store_retry_seconds``; an
``EngineError`` says so (once per outage, then every 30 s). An assessment still not
stored after that is left for the next start (its episode is analysed again then), so
the engine can still go idle. A store that cannot be written at start-up is a
:class:`~dqaf_tui.errors.DqafError` (one line).

The model stages' status (a circuit breaker that opened after a silent or failing
server, and closed again) is re-read every tick: a change is a ``BackendsChanged``.
"""

from __future__ import annotations

import logging
import sqlite3
import threading
import time
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import TYPE_CHECKING

from dqaf_tui.episode import EpisodeState
from dqaf_tui.errors import DqafError
from dqaf_tui.events import (
    Assessed,
    BackendsChanged,
    Discovered,
    EngineError,
    Event,
    StateChanged,
)
from dqaf_tui.fingerprint import fingerprint
from dqaf_tui.session import Session, describe_backends
from dqaf_tui.sources.recorder_activity import last_change_wall
from dqaf_tui.store import Store, episode_key
from dqaf_tui.watch.backlog_passes import BacklogPasses
from dqaf_tui.watch.discovery import episode_dir_of, nothing_to_watch, scan
from dqaf_tui.watch.live import LiveAssessment
from dqaf_tui.watch.observer import start_observer
from dqaf_tui.watch.provisional import is_provisional
from dqaf_tui.watch.store_writes import StoreWrites
from dqaf_tui.watch.tracker import Tracker
from dqaf_tui.watch.work_queue import Job, WorkQueue

if TYPE_CHECKING:
    from watchdog.observers.api import BaseObserver

    from dqaf_tui.analysis.pipeline import Backends
    from dqaf_tui.episode import Episode
    from dqaf_tui.report import Assessment
    from dqaf_tui.task import Task

logger = logging.getLogger(__name__)

#: Seconds the worker waits for another process's claim on an episode (``Store.claim``).
CLAIM_WAIT_S = 600.0


class Engine:
    """Headless engine of ``dqaf-tui watch`` (see module docstring)."""

    def __init__(self, root: Path, session: Session, state_dir: Path | None = None,
                 on_event: Callable[[Event], None] | None = None, quiet_seconds: float = 5.0,
                 live: bool = True, use_polling: bool = False, tick_seconds: float = 0.2,
                 rescan_seconds: float = 10.0, live_every_seconds: float = 0.5,
                 semantic_concurrency: int = 2, store_retry_seconds: float = 300.0) -> None:
        self.root = Path(root).resolve()
        if not self.root.is_dir():
            raise DqafError(f"{root}: not a folder of recordings")
        self.session = session
        self.state_dir = Path(state_dir) if state_dir else self.root / ".dqaf"
        self.store = Store.open(self.state_dir, watch_lock=True)  # one watcher per folder
        self.on_event = on_event or (lambda e: None)
        self.quiet_seconds, self.live, self.use_polling = quiet_seconds, live, use_polling
        self.tick_seconds, self.rescan_seconds = tick_seconds, rescan_seconds
        self.live_every_seconds = live_every_seconds
        self.trackers: dict[str, Tracker] = {}
        self.lives: dict[str, LiveAssessment] = {}
        self._live_at: dict[str, float] = {}
        self._known: set[str] = set()
        self._busy: set[str] = set()   # queued or being analyzed
        self._recorded_here: set[str] = set()  # seen recording by this run
        self.backlog = BacklogPasses(session)  # with model stages: two passes each
        self._announced: set[str] = set()  # trackers whose first state was emitted
        self._dirty: set[Path] = set()
        self._dirty_lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._jobs = WorkQueue(self._quiet)
        self._pool = ThreadPoolExecutor(max_workers=semantic_concurrency,
                                        thread_name_prefix="dqaf-semantic")
        self._threads: list[threading.Thread] = []
        self._observer: BaseObserver | None = None
        self._logged: set[str] = set()  # repeating failures already logged (see _once)
        self._failed: dict[str, str] = {}  # key -> the failure last announced (_failure)
        self.backends_status = "starting"
        self.observer_kind = "none"
        self.store_retry_seconds = store_retry_seconds
        # assessments given up on (store unwritable): key -> content fingerprint
        self.unstored: dict[str, str] = {}
        self._backends: Backends | None = None  # the ones described in backends_status
        self._status_lock = threading.Lock()
        self.writes = StoreWrites(self.store, self.emit, self._stop, store_retry_seconds)

    # --- life cycle ---------------------------------------------------------------

    def start(self) -> None:
        """Resume, start the observer, scan once and start the threads. Raises
        :class:`DqafError` (one line) when the store cannot be written."""
        try:
            resumed = self.store.resume()
        except sqlite3.OperationalError as e:
            raise DqafError(f"{self.store.path}: the state database cannot be written "
                            f"({e}): free space there or name another folder with "
                            "--state-dir") from None
        for key in resumed:
            self.emit(StateChanged(key, state=EpisodeState.COMPLETE,
                                   reason="resumed after a restart"))
        self._warn_remote()
        self._observer, self.observer_kind = start_observer(self.root, self._mark_dirty,
                                                            self.use_polling)
        if not self.rescan():  # nothing yet: say so, and name the backends already
            self._describe_backends(self.root)
            notice = nothing_to_watch(self.root)
            logger.info("%s", notice.message)
            self.emit(notice)
        for target, name in ((self._loop, "dqaf-loop"), (self._work_live, "dqaf-worker"),
                             (self._work_backlog, "dqaf-backlog")):
            t = threading.Thread(target=target, name=name, daemon=True)
            t.start()
            self._threads.append(t)
        logger.info("watching %s (%s), state in %s", self.root, self.observer_kind,
                    self.state_dir)

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._jobs.close()
        if self._observer is not None:
            self._observer.stop()
        for t in self._threads:
            t.join(timeout=5.0)
        self._pool.shutdown(wait=False, cancel_futures=True)
        self.store.close()
        logger.info("stopped watching %s", self.root)

    def emit(self, event: Event) -> None:
        try:
            self.on_event(event)
        except Exception as e:  # a display problem must never stop the engine
            if self._once(f"emit {type(e).__name__}"):  # events come many a second
                logger.exception("passing on a %s event failed (later %s failures are "
                                 "not logged)", type(event).__name__, type(e).__name__)

    def _once(self, failure: str) -> bool:
        """True the first time ``failure`` is seen: a failure that repeats every tick or
        every event is logged once, not until the log rotates away everything else."""
        if failure in self._logged:
            return False
        self._logged.add(failure)
        return True

    def idle(self) -> bool:
        """True when nothing is recording, queued or being analyzed.

        Called from other threads: the trackers are copied in one step (the loop adds
        to them meanwhile). A complete or aborted tracker stays in ``trackers`` until
        a worker takes it, and its key is in ``_busy`` from before it is queued until
        its analysis ends (for a backlog take with model stages, its model pass), so no
        hand-over looks idle."""
        trackers = list(self.trackers.values())
        if self._busy or not self._jobs.empty() \
                or not all(t.state == EpisodeState.FAILED for t in trackers):
            return False
        analyzing = {r.key for r in self.store.episodes(state=EpisodeState.ANALYZING)}
        return not analyzing - self.unstored.keys()

    # --- discovery ----------------------------------------------------------------

    def _mark_dirty(self, path: Path) -> None:
        with self._dirty_lock:
            self._dirty.add(path)
        self._wake.set()

    def rescan(self) -> int:
        """Find every episode folder; track the new ones, skip unchanged assessed ones.
        Returns how many episode folders there are."""
        found = 0
        for d in scan(self.root, on_skip=self._skipped):
            self._consider(d)
            found += 1
        return found

    def _skipped(self, msg: str) -> None:
        """A folder ``scan`` could not search (a name that is not UTF-8): logged and
        announced (``EngineError``) once, though every scan finds it again."""
        if self._once(msg):
            logger.warning("%s", msg)
            self.emit(EngineError(None, message=msg))

    def _consider(self, d: Path) -> None:
        key = episode_key(self.root, d)
        if key in self._busy or (key in self.trackers and not self.trackers[key].finished):
            return
        fp = fingerprint(d)
        if self.unstored.get(key) == fp:
            return  # given up on for this run (see _analyze): assessed at the next start
        row = self.store.episode(key)
        if key in self._known and row is not None and row.fingerprint == fp:
            return
        task, _ = self._task(d)
        self._describe_backends(d)
        # Queued, not recording: only the tracker's first look can say it is being
        # recorded (a finished recording never is), so that is where `recording` comes
        # from, and a `recording` left by an earlier run is not believed either.
        if row is None or row.fingerprint != fp:
            row = self.writes.best_effort(f"recording {key}", lambda: self.store.upsert_episode(
                key, d, fp, "unitree_json", task=task, state=EpisodeState.DISCOVERED))
        pending = self.store.needs_analysis(key, fp)
        state = EpisodeState(row.state) if row is not None else EpisodeState.DISCOVERED
        if not pending and state != EpisodeState.ASSESSED and self._left_provisional(key):
            pending = True  # stopped between its provisional and its final assessment
        if not pending and state != EpisodeState.ASSESSED:
            self.writes.best_effort(f"marking {key} assessed",
                              lambda: self.store.set_state(key, EpisodeState.ASSESSED))
            state = EpisodeState.ASSESSED
        elif pending and state in (EpisodeState.RECORDING, EpisodeState.ASSESSED):
            self.writes.best_effort(f"queueing {key}",
                              lambda: self.store.set_state(key, EpisodeState.DISCOVERED))
            state = EpisodeState.DISCOVERED
        if key not in self._known:
            self._known.add(key)
            self.emit(Discovered(key, path=str(d), task=task, state=state))
        if not pending:
            return
        self._announced.discard(key)
        self.trackers[key] = Tracker(key, d, self.quiet_seconds, robot=self._robot(d))
        self._wake.set()

    def _left_provisional(self, key: str) -> bool:
        """True when ``key``'s latest assessment is a provisional one (a run stopped
        before the final one was stored)."""
        latest = self.store.latest_assessment(key)
        return latest is not None and is_provisional(latest.report)

    def _task(self, d: Path) -> tuple[str | None, str]:
        try:
            task, source = self.session.task_for(d)
            return task.name, source
        except DqafError as e:
            logger.warning("task of %s: %s", d, e)
            self.emit(EngineError(None, message=str(e)))
            return None, "error"

    def _describe_backends(self, d: Path) -> None:
        """Name the backends in use once per run (for the status bar)."""
        if self._backends is not None:
            return
        try:
            task, _ = self.session.task_for(d)
            backends = self.session.backends_for(task)
        except DqafError:
            return
        self._backends = backends
        logger.info("backends: %s (semantic %s, feedback %s)%s", self._status_of(backends),
                    backends.semantic.name if backends.semantic else "none",
                    backends.feedback.name, "".join(f"; {n}" for n in backends.notes))
        self._refresh_backends()

    def _warn_remote(self) -> None:
        """Before any task's backends are known: say at once that the model server is
        not on this machine (frames would leave the station)."""
        from dqaf_tui.llm.config import is_local

        models = self.session.models
        if not models.enabled or is_local(models.server):
            return
        self.backends_status = (f"starting · REMOTE model server {models.server}: frames "
                                "leave the station")
        self.emit(BackendsChanged(None, semantic="none", feedback="none",
                                  detail=self.backends_status))

    def _status_of(self, backends: Backends) -> str:
        models = self.session.models
        return describe_backends(backends, models.enabled,
                                 models.server if models.enabled else None)

    def _refresh_backends(self) -> None:
        """Emit ``BackendsChanged`` when the backends' words changed (a circuit breaker
        opened or closed since)."""
        backends = self._backends
        if backends is None:
            return
        status = self._status_of(backends)
        with self._status_lock:  # the loop and the worker both look
            if status == self.backends_status:
                return
            self.backends_status = status
        self.emit(BackendsChanged(None, semantic=backends.semantic.name if backends.semantic
                                  else "none", feedback=backends.feedback.name,
                                  detail=status))

    def _robot(self, d: Path) -> str | None:
        try:
            return self.session.task_for(d)[0].robot
        except DqafError:
            return None

    # --- the loop -----------------------------------------------------------------

    def _loop(self) -> None:
        last_scan = time.monotonic()
        while not self._stop.is_set():
            self._wake.wait(self.tick_seconds)
            self._wake.clear()
            try:
                self._drain_dirty()
                if time.monotonic() - last_scan >= self.rescan_seconds:
                    last_scan = time.monotonic()
                    self.rescan()
                for key, tr in list(self.trackers.items()):
                    if not tr.finished:
                        self._tick(key, tr)
                        if tr.behind:  # a large file read a piece per tick: tick again
                            self._wake.set()
                self._refresh_backends()
            except Exception as e:  # keep watching whatever happened to one episode
                if self._once(f"loop {type(e).__name__}: {e}"):
                    logger.exception("watch loop (logged once)")
                self.emit(EngineError(None, message=f"watch loop: {type(e).__name__}: {e}"))

    def _drain_dirty(self) -> None:
        with self._dirty_lock:
            paths, self._dirty = self._dirty, set()
        dirs = {d for d in (episode_dir_of(self.root, p) for p in paths) if d is not None}
        for d in sorted(dirs):
            self._consider(d)

    def _tick(self, key: str, tr: Tracker) -> None:
        before = tr.state
        state = tr.tick()
        if state == EpisodeState.DISCOVERED:  # a large file's first look is not over yet
            return
        if state != before or key not in self._announced:  # each state once per tracker
            self._announced.add(key)
            self.writes.best_effort(f"state of {key}", lambda: self.store.set_state(key, state,
                                                                              tr.reason))
            self.emit(StateChanged(key, state=state, reason=tr.reason))
        if state == EpisodeState.RECORDING:
            self._recorded_here.add(key)
        if state == EpisodeState.RECORDING and tr.new_frames and self.live:
            now = time.monotonic()
            if now - self._live_at.get(key, 0.0) >= self.live_every_seconds:
                self._live_at[key] = now
                self._feed_live(key, tr)
        if state in (EpisodeState.COMPLETE, EpisodeState.ABORTED):
            self._busy.add(key)
            self._jobs.put(key, Job.LIVE if key in self._recorded_here else Job.BACKLOG)
        elif state == EpisodeState.FAILED:
            self._failure(key, tr.reason or "failed")

    def _feed_live(self, key: str, tr: Tracker) -> None:
        ep = tr.episode()
        if ep is None:
            return
        if key not in self.lives:
            task, source = self.session.task_for(tr.path)
            self.lives[key] = LiveAssessment(key, task, self.session.backends_for(task),
                                             self.session.context(source), self.emit, self._pool)
        self.lives[key].on_frames(ep)

    # --- the worker ---------------------------------------------------------------

    def _quiet(self) -> bool:
        """No take is being recorded, nor waits for or gets its assessment: the model
        server is free for the backlog (``watch.work_queue``)."""
        trackers = list(self.trackers.values())
        return not any(t.state == EpisodeState.RECORDING for t in trackers) \
            and not (self._busy & self._recorded_here)

    def _work_live(self) -> None:
        while (key := self._jobs.get_live()) is not None:
            self._run(key, Job.LIVE)

    def _work_backlog(self) -> None:
        while (got := self._jobs.get_backlog()) is not None:
            self._run(*got)

    def _run(self, key: str, job: Job) -> None:
        try:
            self._analyze(key, job)
        except Exception as e:  # one bad episode never stops the others
            self.backlog.waiting.pop(key, None)
            if self._stop.is_set():
                return  # stopping: the store may be closed; resumed at the next start
            reason = str(e) if isinstance(e, DqafError) else f"{type(e).__name__}: {e}"
            # a reader's DqafError says it all; anything else is a bug: keep its trace
            logger.log(logging.WARNING if isinstance(e, DqafError) else logging.ERROR,
                       "assessing %s failed: %s", key, reason,
                       exc_info=not isinstance(e, DqafError))
            self._store_failure(key, reason)
            self.emit(StateChanged(key, state=EpisodeState.FAILED, reason=reason))
            self._failure(key, reason)
        finally:
            if key not in self.backlog.waiting:  # else its model pass is queued: busy
                self._busy.discard(key)
            if job is Job.LIVE:
                self._jobs.wake()  # the backlog's model pass may go on
            self._refresh_backends()

    def _failure(self, key: str, reason: str) -> None:
        """Announce ``key``'s failure (``EngineError``) unless it is the one last
        announced for ``key``: a failed episode that grows and fails again for the same
        reason is said once (its ``failed`` state is still emitted each time)."""
        if self._failed.get(key) == reason:
            return
        self._failed[key] = reason
        logger.warning("%s failed: %s", key, reason)
        self.emit(EngineError(key, message=reason))

    def _store_failure(self, key: str, reason: str) -> None:
        self.writes.best_effort(f"failure of {key}",
                          lambda: self.store.set_state(key, EpisodeState.FAILED, reason))

    def _analyze(self, key: str, job: Job = Job.LIVE) -> None:
        """Claim ``key`` (``Store.claim``: another process, such as ``export``, may be
        assessing it), then assess it unless that process stored an assessment of its
        current content meanwhile. The claim is held until the final assessment is
        stored: the provisional one is stored on this thread, from within
        ``LiveAssessment.finish``, before the final one is computed."""
        claim = self.store.claim(key, wait_s=CLAIM_WAIT_S)
        if claim is None:
            raise DqafError(f"{key}: another dqaf-tui process has been assessing it for "
                            f"{CLAIM_WAIT_S:g} s")
        with claim:
            latest = self.store.latest_assessment(key)
            path = self.backlog.waiting[key].path if job is Job.MODELS \
                else self.trackers[key].path
            if latest is not None and not is_provisional(latest.report) \
                    and not self.store.needs_analysis(key, fingerprint(path)):
                self.trackers.pop(key, None)
                self.lives.pop(key, None)
                self.backlog.waiting.pop(key, None)
                self.writes.best_effort(f"state of {key}",
                                  lambda: self.store.set_state(key, EpisodeState.ASSESSED))
                latency = max(0.0, time.time() - last_change_wall(path))
                self.emit(Assessed(key, assessment_id=latest.id, latency_s=round(latency, 3),
                                   provisional=False, summary={
                                       "score": latest.score, "verdict": latest.verdict,
                                       "major": latest.major, "minor": latest.minor,
                                       "provisional": False}))
                return
            if job is Job.MODELS:
                self._models_pass(key)
            else:
                self._analyze_claimed(key, job)

    def _analyze_claimed(self, key: str, job: Job) -> None:
        from dqaf_tui.analysis.pipeline import assess

        tr = self.trackers.pop(key)
        self.unstored.pop(key, None)
        self.writes.best_effort(f"state of {key}",
                          lambda: self.store.set_state(key, EpisodeState.ANALYZING))
        self.emit(StateChanged(key, state=EpisodeState.ANALYZING))
        ep = tr.episode()
        if ep is None:
            why = "; ".join(tr.problems)
            raise DqafError(f"{tr.path}: holds no complete frame" + (f" ({why})" if why else ""))
        task, source = self.session.task_for(tr.path)
        fp = fingerprint(tr.path)
        live = self.lives.pop(key, None)
        if live is not None:
            def shown(a: Assessment) -> None:
                self._store(key, tr.path, ep, task, fp, a, True)

            report = live.finish(ep, provisional=shown)
        elif job is Job.BACKLOG and (guess := self.backlog.first(ep, task, source)) \
                and self._store(key, tr.path, ep, task, fp, guess, True):
            self.backlog.wait(key, ep, tr.path, fp)
            self._jobs.put(key, Job.MODELS)
            return
        else:
            report = assess(ep, task, self.session.backends_for(task), self.session.context(source))
        self._store_final(key, tr.path, ep, task, fp, report)

    def _models_pass(self, key: str) -> None:
        got = self.backlog.models(key)
        if got is not None:
            w, task, report = got
            self._store_final(key, w.path, w.episode, task, w.fingerprint, report)

    def _store_final(self, key: str, path: Path, ep: Episode, task: Task, fp: str,
                     report: Assessment) -> None:
        if not self._store(key, path, ep, task, fp, report, False):
            self.unstored[key] = fp
            msg = (f"the assessment of {key} could not be stored within "
                   f"{self.store_retry_seconds:g} s: it is assessed again at the next start")
            logger.error("%s", msg)
            self.emit(EngineError(key, message=msg))

    def _store(self, key: str, path: Path, ep: Episode, task: Task, fp: str,
               report: Assessment, provisional: bool) -> bool:
        """Store ``report`` and announce it (``Assessed``); False when it could not be
        stored. A provisional one is tried once (the final one follows) and leaves the
        episode ``analyzing``; the final one is retried (``StoreWrites.retrying``)."""
        dump = report.model_dump(mode="json")
        # Who recorded it: the station's operator for a take recorded while watching;
        # nobody known for one found already recorded (an earlier run's name is kept).
        operator = self.session.operator if key in self._recorded_here else None

        def write() -> int:
            self.store.upsert_episode(key, path, fp, ep.source_format.value, task=task.name,
                                      operator=operator, state=EpisodeState.ANALYZING)
            return self.store.add_assessment(key, dump, fp)

        what = f"storing the {'provisional ' if provisional else ''}assessment of {key}"
        write_with = self.writes.best_effort if provisional else self.writes.retrying
        aid = write_with(what, write)
        if aid is None:
            return False
        if provisional:  # until the final one is stored (a crash: analysed again)
            self.writes.best_effort(f"state of {key}",
                              lambda: self.store.set_state(key, EpisodeState.ANALYZING))
        latency = max(0.0, time.time() - last_change_wall(path))
        self.emit(Assessed(key, assessment_id=aid, latency_s=round(latency, 3),
                           provisional=provisional, summary={
                               "score": report.quality.score, "verdict": report.verdict,
                               "major": report.errors.major, "minor": report.errors.minor,
                               "provisional": provisional}))
        return True

    # --- decisions ----------------------------------------------------------------

    def decide(self, key: str, action: str, operator: str, reason: str | None = None,
               feedback_shown: bool = False, assessment_id: int | None = None) -> int:
        """Append a decision (accept/redo/undo) on the assessment the operator saw:
        ``assessment_id`` (the ``Assessed`` event's id of what is on screen, which may
        be a provisional assessment), else the episode's latest assessment."""
        if assessment_id is None:
            latest = self.store.latest_assessment(key)
            assessment_id = latest.id if latest else None
        row = self.store.episode(key)
        return self.store.record_decision(
            key, action, operator, task=row.task if row else None, reason=reason,
            assessment_id=assessment_id, feedback_shown=feedback_shown)
