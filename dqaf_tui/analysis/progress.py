"""Kinematic progress: the semantic stage without a camera or a model.

The episode's measured arm joints and hand closures are aligned to the task's expert
reference demonstration(s); the aligned reference time, read through the reference's
captioned frames, gives subtask, completion and progress. Numeric core: ``alignment.py``.

1. Features on a 10 Hz grid (causal box average): the 14 arm joints of the measured
   state (a column without any finite value falls back to the command), z-scored with
   the references' pooled statistics (std floored at 0.2 rad, so the idle arm's noise
   and offsets are not distance), and each hand's closure z-scored and scaled by
   ``hand_weight``. The hands are the clearest phase signal of a grasping task (open
   before the grasp, closed while carrying, open after the release): on the 12 real
   G1 pick episodes, one episode as reference for the 11 others, the mean progress
   error falls from 17 to 13 points and plans read as completed from 68 % to 83 %.
   ``hand_weight=0`` aligns the arms alone.
2. Alignment: ``alignment.align_causal``, an online DTW that can also move backwards
   and restart. Why neither global DTW nor nearest neighbour: global DTW is monotone
   by construction and needs the whole episode, so it can neither show a regression
   nor run while recording; per-pose nearest neighbour is causal and can go back, but
   it is ambiguous wherever a task revisits poses (the arm passes the same poses on the
   way out and back, and ends where it started) and jitters with noise. The recursion
   is causal (the match at row ``n`` uses rows ``0..n``), absorbs time warping,
   follows a sustained regression backwards (one switch cost, then a price per row),
   and its accumulated cost is the continuity prior that resolves revisited poses. Its
   pace prior is gated by the episode's own motion (``mobility``): while the operator
   moves, progress advances at the reference's pace unless the poses say otherwise;
   while they hold still, it stays (a stall reads as a stall).
3. Several references: each is mapped once onto the first one's timeline (the one the
   caption times describe) by monotone DTW; per row the aligned time is the median of
   the references' (``combine="median"``), or that of the reference with the lowest
   running mean cost (``combine="best"``; for demonstrations of different styles).
4. Plan mapping, with ``T`` the first reference's motion end (last grid row whose
   feature speed exceeds 10 % of its P95; a final hold counts as done): subtask ``i`` =
   the last caption frame with ``t <= tau``, ``c = 100 (tau - s_i) / (s_next - s_i)``
   (``s_next`` the next subtask's first frame, or ``T``), progress ``progress_of(i, c,
   L)``. Without a plan: one step, "Complete the task"; without frames: the plan's
   steps split ``[0, T]`` evenly; both give ``progress = 100 tau / T``.

End state (:meth:`KinematicProgress.end_state`, for judging completion at the end of
an episode, ``completion.py``): the mean feature row of the episode's last
``END_WINDOW_S`` (0.5 s) against each reference's, as an RMS z-distance; it matches
within ``max(END_TOLERANCE, 1.5 x the largest distance between two references' end
states)``. On the 12 real G1 pick episodes (3 references) clean takes end 0-0.8 from
the nearest reference end state, whatever their pace and idle ends; a take cut at half
ends 0.4-1.5 from it, so the end state alone does not tell completion: ``completion.py``
also asks that the trace reached the end of the plan first.

Anomaly flag ``z_t``: the mean matched cost over the last ``window_s`` (RMS z-distance)
exceeds ``anomaly_cost`` for every reference: the pose is far from every expert pose.
Default ``max(2.0, 1.5 P95)`` of the references' windowed costs against each other
(2.0 with one reference; aligning one real episode to another costs 0.55 median, 1.23
P95). ``confidence`` is ``low`` when the cost exceeds half of it or the references
disagree by more than 20 % of ``T``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from dqaf_tui.analysis import alignment as al
from dqaf_tui.analysis.backends import EndState, progress_of
from dqaf_tui.episode import Episode
from dqaf_tui.errors import IncompatibleEpisodeError
from dqaf_tui.report import SemanticUpdate
from dqaf_tui.robots import HANDS
from dqaf_tui.task import Task

SINGLE_STEP_PLAN = "Complete the task"
END_WINDOW_S = 0.5
END_TOLERANCE = 1.0
#: Largest alignment stack (cells: queries x rows x reference rows) of one batch: 32 MB.
BATCH_CELLS = 4_000_000


def _features(ep: Episode, t_end: float | None, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Grid features ``[arms (14), closures (0-2)]`` and the raw arm grid (radians)."""
    arms = ep.arms("state").astype(np.float64)
    cmd = ep.arms("command")
    dead = ~np.isfinite(arms).any(axis=0)
    arms[:, dead] = cmd[:, dead]
    cols = [arms]
    for h in HANDS:
        c = ep.hand_closure(h, "state") if h in ep.hands() else None
        if c is not None and not np.isfinite(c).any():
            c = ep.hand_closure(h, "command")
        cols.append((np.full(ep.n_frames, np.nan) if c is None else c)[:, None])
    grid = al.resample(ep.t, np.concatenate(cols, axis=1), dt, t_end)
    return grid, grid[:, :arms.shape[1]]


@dataclass(frozen=True)
class _Phases:
    """Plan mapping on the primary reference timeline (module docstring, step 4)."""

    plan: tuple[str, ...]
    starts: tuple[float, ...]
    subtasks: tuple[int, ...]
    end: float

    @classmethod
    def of(cls, task: Task, motion_end: float, duration: float) -> _Phases:
        plan = tuple(task.plan) or (SINGLE_STEP_PLAN,)
        frames = sorted(task.reference.frames, key=lambda f: f.t) if task.reference else []
        if task.plan and frames:
            starts, subs = [0.0], [frames[0].subtask]
            for f in frames[1:]:
                if f.subtask != subs[-1]:
                    starts.append(f.t)
                    subs.append(f.subtask)
        else:
            starts = [motion_end * k / len(plan) for k in range(len(plan))]
            subs = list(range(1, len(plan) + 1))
        end = motion_end if motion_end > starts[-1] else max(duration, starts[-1] + 0.1)
        return cls(plan, tuple(starts), tuple(subs), end)

    def locate(self, tau: float) -> tuple[int, float, float]:
        """``(subtask, completion 0..100, progress 0..100)`` at reference time ``tau``."""
        k = max(int(np.searchsorted(self.starts, tau, side="right")) - 1, 0)
        nxt = self.starts[k + 1] if k + 1 < len(self.starts) else self.end
        frac = (tau - self.starts[k]) / max(nxt - self.starts[k], 1e-6)
        c = 100.0 * float(np.clip(frac, 0.0, 1.0))
        i = self.subtasks[k]
        return i, c, progress_of(i, c, len(self.plan))


@dataclass(frozen=True)
class _Match:
    """Per grid row of the query: aligned primary time, windowed matched cost (the
    lowest over the references) and the spread of the references' aligned times."""

    tau: np.ndarray
    cost: np.ndarray
    spread: np.ndarray


class KinematicProgress:
    """Semantic backend from reference alignment (module docstring). ``references[0]``
    is the demonstration whose timeline ``task.reference.frames`` describes."""

    name = "kinematic"

    def __init__(self, references: Sequence[Episode], task: Task, *, hand_weight: float = 1.0,
                 params: al.AlignParams | None = None, combine: str = "median",
                 window_s: float = 1.0, anomaly_cost: float | None = None,
                 dt: float = al.GRID_DT) -> None:
        if combine not in ("best", "median"):
            raise ValueError(f"combine must be 'best' or 'median', not {combine!r}")
        feats = [_features(r, None, dt)[0] for r in references if r.n_frames > 0]
        if not feats:
            raise ValueError("kinematic progress needs at least one non-empty reference")
        self.task, self.dt, self.combine = task, dt, combine  # task: the one prepared for
        self.params = params or al.AlignParams()
        self.window = max(1, round(window_s / dt))
        self.n_arm = feats[0].shape[1] - len(HANDS)
        if any(f.shape[1] != feats[0].shape[1] for f in feats):
            raise ValueError("the reference episodes do not have the same arm joints")
        norm = al.Normalizer.fit([f[:, :self.n_arm] for f in feats])
        hands = np.concatenate(feats)[:, self.n_arm:]
        ok = np.isfinite(hands)
        h_mean = np.array([hands[ok[:, c], c].mean() if ok[:, c].any() else 0.0
                           for c in range(hands.shape[1])])
        h_std = np.array([hands[ok[:, c], c].std() if ok[:, c].any() else 0.0
                          for c in range(hands.shape[1])])
        use = (h_std > 1e-9) & (hand_weight > 0)
        self._mean = np.r_[norm.mean, h_mean]
        self._scale = np.r_[norm.scale, np.maximum(h_std, 0.05) / max(hand_weight, 1e-9)]
        self._cols = np.r_[np.ones(self.n_arm, bool), use]
        self._refs = [self._z(f) for f in feats]
        self.durations = [len(f) * dt for f in feats]
        self._maps = [np.arange(len(self._refs[0])) * dt]
        for r in self._refs[1:]:
            path = al.monotone_map(al.local_costs(r, self._refs[0]))
            self._maps.append(np.maximum.accumulate(path) * dt)
        self.motion_end = self._motion_end(self._refs[0])
        k = max(1, round(END_WINDOW_S / dt))
        self._ends = [r[-k:].mean(axis=0) for r in self._refs]
        gaps = [float(al.local_costs(a[None], b[None])[0, 0])
                for i, a in enumerate(self._ends) for b in self._ends[i + 1:]]
        self.end_tolerance = max([END_TOLERANCE, *(1.5 * g for g in gaps)])
        self.moving_speed = self._moving_speed()
        self.anomaly_cost = anomaly_cost if anomaly_cost is not None else self._calibrate()

    @property
    def normalized_references(self) -> tuple[np.ndarray, ...]:
        """The references' grid features as the alignment sees them (z-scored)."""
        return tuple(self._refs)

    def _z(self, f: np.ndarray) -> np.ndarray:
        z = (f - self._mean) / self._scale
        return np.where(np.isfinite(z), z, 0.0)[:, self._cols]

    def _motion_end(self, ref: np.ndarray) -> float:
        """End of the last grid row whose feature speed exceeds 10 % of its P95."""
        if len(ref) < 2:
            return len(ref) * self.dt
        speed = np.linalg.norm(np.diff(ref, axis=0), axis=1)
        moving = np.flatnonzero(speed > 0.1 * np.percentile(speed, 95))
        return float((moving[-1] + 1) * self.dt) if moving.size else len(ref) * self.dt

    def _moving_speed(self) -> float:
        """Median row-to-row feature speed of the references while they move."""
        speeds = [np.linalg.norm(np.diff(r, axis=0), axis=1) for r in self._refs if len(r) > 1]
        sp = np.concatenate(speeds) if speeds else np.zeros(0)
        moving = sp[sp > 0.1 * np.percentile(sp, 95)] if sp.size else sp
        return float(np.median(moving)) if moving.size else 1.0

    def mobility(self, q: np.ndarray) -> np.ndarray:
        """``clip(v_n / v_ref, 0, 1)``: the episode's own feature speed (causal mean over
        3 rows) relative to the references' moving speed; 0 when it holds still."""
        if len(q) < 2:
            return np.zeros(len(q))
        sp = np.r_[0.0, np.linalg.norm(np.diff(q, axis=0), axis=1)]
        cs = np.cumsum(np.r_[0.0, sp])
        n = np.arange(1, len(sp) + 1)
        lo = np.maximum(n - 3, 0)
        return np.clip((cs[n] - cs[lo]) / (n - lo) / max(self.moving_speed, 1e-9), 0.0, 1.0)

    def _calibrate(self) -> float:
        """``max(2.0, 1.5 x P95)`` of the leave-one-out windowed costs between references."""
        costs = []
        for k, r in enumerate(self._refs):
            others = [o for i, o in enumerate(self._refs) if i != k]
            if others:
                costs.append(np.min([w for _, _, w in self._align(r, others)], axis=0))
        return max(2.0, 1.5 * float(np.percentile(np.concatenate(costs), 95))) if costs else 2.0

    def _align(self, q: np.ndarray, refs: Sequence[np.ndarray]
               ) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per reference: matched rows ``j``, their cost ``m`` and its causal mean over
        ``window`` rows."""
        return self._align_batch([q], refs)[0]

    def _align_batch(self, qs: Sequence[np.ndarray], refs: Sequence[np.ndarray]
                     ) -> list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
        """:meth:`_align` of every query, all against all references in one vectorized
        pass: the stack holds one row per (query, reference), queries padded at the end
        (the alignment is causal: the padding never changes a query's own rows)."""
        n_max, width = max(len(q) for q in qs), max(len(r) for r in refs)
        stack = np.full((len(qs) * len(refs), n_max, width), np.inf)
        mobility = np.ones((len(qs) * len(refs), n_max))
        costs = []
        for a, q in enumerate(qs):
            mob = self.mobility(q)
            for b, r in enumerate(refs):
                k = a * len(refs) + b
                c = al.local_costs(q, r)
                stack[k, :len(q), :len(r)] = c
                stack[k, len(q):, :len(r)] = 0.0
                mobility[k, :len(q)] = mob
                costs.append(c)
        js = al.align_causal(stack, self.params, mobility)
        out: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
        for a, q in enumerate(qs):
            n = np.arange(1, len(q) + 1)
            lo = np.maximum(n - self.window, 0)
            per_ref = []
            for b in range(len(refs)):
                k = a * len(refs) + b
                j = js[k, :len(q)]
                m = costs[k][np.arange(len(q)), j]
                cs = np.cumsum(np.r_[0.0, m])
                per_ref.append((j, m, (cs[n] - cs[lo]) / (n - lo)))
            out.append(per_ref)
        return out

    def _matches(self, qs: Sequence[np.ndarray]) -> list[_Match]:
        """The match of every query (rows of features, z-scored) to the references."""
        out = []
        for aligned in self._align_batch(qs, self._refs):
            tau = np.asarray([mp[j] for mp, (j, _, _) in zip(self._maps, aligned, strict=True)])
            wc = np.asarray([w for _, _, w in aligned])
            if self.combine == "best":
                runs = np.asarray([np.cumsum(m) / np.arange(1, len(m) + 1)
                                   for _, m, _ in aligned])
                chosen = tau[np.argmin(runs, axis=0), np.arange(tau.shape[1])]
            else:
                chosen = np.median(tau, axis=0)
            out.append(_Match(chosen, wc.min(axis=0), np.ptp(tau, axis=0)))
        return out

    def _phases(self, task: Task) -> _Phases:
        return _Phases.of(task, self.motion_end, self.durations[0])

    def _row(self, ph: _Phases, match: _Match, arms: np.ndarray, k: int,
             t: float) -> SemanticUpdate:
        tau = float(match.tau[k])
        i, c, p = ph.locate(tau)
        anomaly = bool(match.cost[k] > self.anomaly_cost)
        weak = match.cost[k] > 0.5 * self.anomaly_cost
        wide = len(self._refs) > 1 and match.spread[k] > 0.2 * ph.end
        why = (f"{self._mover(arms, k)} matches the reference at {tau:.1f} s of "
               f"{ph.end:.1f} s: {ph.plan[i - 1]}")
        if len(self._refs) > 1:
            why += f" ({self.combine} of {len(self._refs)} references)"
        if anomaly:
            why += (f"; the pose is far from every reference (distance "
                    f"{match.cost[k]:.2f} > {self.anomaly_cost:.2f})")
        return SemanticUpdate(t=round(float(t), 6), progress=round(p, 3), subtask=i,
                              completion=round(c, 3), rationale=why, anomaly=anomaly,
                              source="kinematic", confidence="low" if weak or wide else "high")

    def _mover(self, arms: np.ndarray, k: int) -> str:
        """Which arm moved most over the last update interval (2.5 s), in words."""
        seg = arms[max(0, k - round(2.5 / self.dt)):k + 1]
        if len(seg) < 2 or arms.shape[1] != 14:
            return "arm pose"
        path = np.nan_to_num(np.abs(np.diff(seg, axis=0)))
        left, right = float(path[:, :7].sum()), float(path[:, 7:].sum())
        if max(left, right) < 0.05:
            return "arms still; pose"
        return f"{'right' if right >= left else 'left'} arm pose"

    def _prepare(self, episode: Episode, t_end: float | None) -> tuple[_Match, np.ndarray]:
        return self._prepare_many([episode], t_end)[0]

    def _prepare_many(self, episodes: Sequence[Episode], t_end: float | None = None
                      ) -> list[tuple[_Match, np.ndarray]]:
        """(match, raw arm grid) of each episode, aligned in batches of at most
        ``BATCH_CELLS`` cost cells (bounded memory for long episodes)."""
        grids = [_features(ep, t_end, self.dt) for ep in episodes]
        for ep, (_, arms) in zip(episodes, grids, strict=True):
            if arms.shape[1] != self.n_arm:
                raise IncompatibleEpisodeError(f"episode {ep.id} has {arms.shape[1]} arm "
                                               f"joints, the references have {self.n_arm}")
        qs = [self._z(feats) for feats, _ in grids]
        cells = max(len(r) for r in self._refs) * len(self._refs)
        matches: list[_Match] = []
        start = 0
        while start < len(qs):
            stop, rows = start + 1, len(qs[start])
            while stop < len(qs) and (stop - start + 1) * max(rows, len(qs[stop])) * cells \
                    <= BATCH_CELLS:
                rows = max(rows, len(qs[stop]))
                stop += 1
            matches += self._matches(qs[start:stop])
            start = stop
        return [(m, arms) for m, (_, arms) in zip(matches, grids, strict=True)]

    def end_state(self, episode: Episode) -> EndState | None:
        """The episode's final pose against the references' (module docstring); None
        for an empty episode or one whose arms differ from the references'."""
        if episode.n_frames == 0:
            return None
        feats, arms = _features(episode, None, self.dt)
        if arms.shape[1] != self.n_arm:
            return None
        k = max(1, round(END_WINDOW_S / self.dt))
        end = self._z(feats)[-k:].mean(axis=0)
        d = min(float(al.local_costs(end[None], r[None])[0, 0]) for r in self._ends)
        return EndState(round(d, 4), round(self.end_tolerance, 4))

    def update(self, episode: Episode, task: Task, t: float) -> SemanticUpdate:
        """The update at ``t`` (s from the first frame) from the samples up to ``t`` only."""
        n = int(np.searchsorted(episode.t - episode.t[0], t + 1e-9, side="right")) \
            if episode.n_frames else 0
        if n == 0:
            i, c, p = self._phases(task).locate(0.0)
            return SemanticUpdate(t=round(float(t), 6), progress=p, subtask=i, completion=c,
                                  rationale="no samples yet", confidence="low")
        sub = _truncate(episode, n)
        match, arms = self._prepare(sub, float(sub.t[-1] - sub.t[0]))
        return self._row(self._phases(task), match, arms, len(match.tau) - 1, t)

    def trace(self, episode: Episode, task: Task, times: Sequence[float]) -> list[SemanticUpdate]:
        """Updates at ``times`` from one alignment of the whole episode; identical to
        :meth:`update` at each time, because the alignment is causal: the row read at
        ``t`` is the last grid row complete at the last sample ``<= t``."""
        return self.trace_many([episode], task, [times])[0]

    def trace_many(self, episodes: Sequence[Episode], task: Task,
                   times: Sequence[Sequence[float]]) -> list[list[SemanticUpdate]]:
        """:meth:`trace` of each episode (the same updates), the episodes aligned
        together: one pass of the recursion serves many episodes, which is most of
        the cost of assessing a folder of them."""
        ready = [ep for ep in episodes if ep.n_frames > 0]
        prepared = dict(zip(map(id, ready), self._prepare_many(ready), strict=True))
        ph = self._phases(task)
        out = []
        for ep, ts in zip(episodes, times, strict=True):
            if id(ep) not in prepared:
                out.append([self.update(ep, task, t) for t in ts])
                continue
            match, arms = prepared[id(ep)]
            rel = ep.t - ep.t[0]
            updates = []
            for t in ts:
                n = int(np.searchsorted(rel, t + 1e-9, side="right"))
                if n == 0:
                    updates.append(self.update(ep, task, t))
                    continue
                k = min(al.grid_rows(float(rel[n - 1]), self.dt), len(match.tau)) - 1
                updates.append(self._row(ph, match, arms, k, t))
            out.append(updates)
        return out


def _truncate(ep: Episode, n: int) -> Episode:
    """The first ``n`` samples of an episode (views of its arrays, nothing copied)."""
    if n == ep.n_frames:
        return ep
    return Episode(id=ep.id, path=ep.path, source_format=ep.source_format, robot=ep.robot,
                   fps=ep.fps, t=ep.t[:n], state=ep.state[:n], command=ep.command[:n],
                   status=ep.status, frames=ep.frames, task_text=ep.task_text, meta=ep.meta)
