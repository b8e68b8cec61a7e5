"""Causal, regression-aware alignment of a joint trajectory to a reference trajectory.

The numeric core of the kinematic progress backend (``progress.py``):

- :func:`resample`: a causal box average onto a fixed grid ``g_k = k dt`` (seconds from
  the first sample, ``dt = 0.1 s`` by default). Grid row ``k`` is the mean of the
  samples with ``g_{k-1} < t <= g_k`` (row 0: the first sample). A row is complete as
  soon as time ``g_k`` has been recorded, so truncating an episode at ``t`` leaves the
  rows ``k <= floor(t / dt)`` unchanged: the basis of causality.
- :class:`Normalizer`: per-joint z-score from the references' statistics,
  ``z = (x - mean) / max(std, floor)``; the floor keeps joints that barely move in the
  references (the idle arm) from turning their noise into distance.
- :func:`local_costs`: ``C[n, j] = sqrt(mean_d (z_n,d - r_j,d)^2)``, the RMS z-distance
  of query row ``n`` to reference row ``j``.
- :func:`align_causal`: the forward recursion below; its per-step argmin is the
  matched reference row.
- :func:`monotone_map`: ordinary (monotone, whole-sequence) DTW of one reference onto
  another, used to put several references on one timeline.

Forward recursion (details in :func:`align_causal`): a DTW-like cumulative cost
``D[n, j]`` over reference rows, with two modes, moving forward (advance 0..F rows per
step at a cost ``a(d)`` that depends on whether the episode itself moves) and moving
backward (``retreat_cost`` per row, ``switch_cost`` to enter or leave the mode), plus a
restart anywhere for ``jump_cost``; the virtual start is row 0. The filtered estimate
``j*(n) = argmin_j D[n, j]`` depends on rows ``0..n`` only. Advancing 0..F rows per step
absorbs time warping as DTW does; the backward mode follows a regression along the
reference path; the restart recovers after a mismatch. The accumulated cost is the
continuity prior: a pose seen at two times of the reference (the arm passes the same
poses on the way out and back) is resolved by what came before it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

GRID_DT = 0.1


def grid_rows(t_rel_end: float, dt: float = GRID_DT) -> int:
    """Number of complete grid rows once time ``t_rel_end`` (s from the first sample)
    has been recorded: ``floor(t_rel_end / dt) + 1``."""
    return int(np.floor(max(t_rel_end, 0.0) / dt + 1e-6)) + 1


def resample(t: np.ndarray, x: np.ndarray, dt: float = GRID_DT,
             t_end: float | None = None) -> np.ndarray:
    """Causal box average of ``x`` (N, d) sampled at ``t`` onto the grid (module docstring).

    ``t_end`` (s from the first sample, default the last sample) limits the grid to the
    rows complete at that time. NaN samples are ignored; a row without any finite sample
    repeats the previous row (NaN before the first finite sample).
    """
    x = np.asarray(x, dtype=np.float64)
    if len(t) == 0:
        return np.zeros((0, x.shape[1]))
    rel = np.asarray(t, dtype=np.float64) - float(t[0])
    last = float(rel[-1]) if t_end is None else float(t_end)
    k = grid_rows(last, dt)
    b = np.ceil(rel / dt - 1e-6).astype(np.int64)
    keep = b < k
    b, xs = b[keep], x[keep]
    finite = np.isfinite(xs)
    values, present = np.where(finite, xs, 0.0), finite.astype(np.float64)
    d = x.shape[1]
    sums: np.ndarray
    counts: np.ndarray
    if len(b) and b.min() >= 0:
        # one bincount over (row, column) cells: each cell adds its samples in input
        # order, from 0.0, as ``np.add.at`` does (the same sums, bit for bit), in one
        # pass instead of one indexed update per sample
        cells = (b[:, None] * d + np.arange(d)).ravel()
        sums = np.bincount(cells, values.ravel(), k * d).reshape(k, d)
        counts = np.bincount(cells, present.ravel(), k * d).reshape(k, d)
    else:  # times before the first sample's (unsorted): rows counted from the end
        sums, counts = np.zeros((k, d)), np.zeros((k, d))
        np.add.at(sums, b, values)
        np.add.at(counts, b, present)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = sums / counts
    # zero-order hold over empty rows, per column (causal forward fill)
    for c in range(out.shape[1]):
        col = out[:, c]
        bad = ~np.isfinite(col)
        if bad.any():
            idx = np.where(~bad, np.arange(k), -1)
            np.maximum.accumulate(idx, out=idx)
            col[:] = np.where(idx >= 0, col[np.maximum(idx, 0)], np.nan)
    return out


@dataclass(frozen=True)
class Normalizer:
    """``z = (x - mean) / scale`` per joint, ``scale = max(std, floor)``."""

    mean: np.ndarray
    scale: np.ndarray

    @classmethod
    def fit(cls, samples: list[np.ndarray], abs_floor: float = 0.2,
            rel_floor: float = 0.2) -> Normalizer:
        """Statistics pooled over the references' grid rows; the floor is
        ``max(abs_floor rad, rel_floor * largest joint std)``."""
        x = np.concatenate(samples, axis=0)
        with warnings.catch_warnings():  # an all-NaN column: mean 0, std floor
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(x, axis=0)
            std = np.nanstd(x, axis=0)
        mean = np.where(np.isfinite(mean), mean, 0.0)
        std = np.where(np.isfinite(std), std, 0.0)
        floor = max(abs_floor, rel_floor * float(std.max(initial=0.0)))
        return cls(mean, np.maximum(std, floor))

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / self.scale


def local_costs(query: np.ndarray, ref: np.ndarray) -> np.ndarray:
    """``C[n, j]`` = RMS distance between normalized rows (N, M)."""
    q2 = np.einsum("nd,nd->n", query, query)[:, None]
    r2 = np.einsum("md,md->m", ref, ref)[None, :]
    d2 = np.maximum(q2 + r2 - 2.0 * query @ ref.T, 0.0)
    return np.sqrt(d2 / max(query.shape[1], 1))


@dataclass(frozen=True)
class AlignParams:
    """Transition costs of the forward recursion, in units of the local cost (RMS z).

    One grid row is ``dt = 0.1 s`` of the reference; ``mu_n`` in [0, 1] is the
    episode's own mobility at step ``n`` (1 moving at the references' pace, 0 still).

    - ``pause_cost``: staying on a row for one step costs ``pause_cost mu_n``, and
      advancing one row costs ``still_cost (1 - mu_n)``: the pace prior. While the
      operator moves and the poses do not tell (a stretch performed differently from
      the reference) the match advances at the reference's pace; while the operator
      holds still, it stays. Evidence must pay for the other choice.
    - ``skip_cost``: per extra row when advancing 2..``max_advance`` rows in one step.
    - ``still_cost``: see ``pause_cost``.
    - ``switch_cost``: entering or leaving the backward mode. Paying it once per
      regression, not per step, makes a sustained regression cheap to follow (only
      ``retreat_cost`` per row) while a back-and-forth jitter costs ``2 switch_cost``
      per reversal; ``switch_cost >= pause_cost`` so that jitter never beats pausing.
    - ``retreat_cost``: per reference row moved backwards.
    - ``jump_cost``: restart anywhere (in forward mode), the last resort after a
      sustained mismatch.

    Defaults chosen on the 12 real G1 pick episodes (each one as the reference of the
    11 others: progress error against closure-derived phases, plans read as complete,
    false sustained drops) and on synthetic time-warped, backtracking and stalled
    copies of a reference (all must read correctly). Weaker priors follow regressions
    sooner but raise false drops on real episodes; stronger ones miss regressions.
    """

    max_advance: int = 4
    max_retreat: int = 4
    pause_cost: float = 0.5
    still_cost: float = 0.3
    skip_cost: float = 0.02
    switch_cost: float = 1.0
    retreat_cost: float = 0.7
    jump_cost: float = 40.0


def align_causal(cost: np.ndarray, params: AlignParams | None = None,
                 mobility: np.ndarray | None = None) -> np.ndarray:
    """Filtered match ``j*(n)`` (N,) of every query row (module docstring).

    Two modes per row, forward ``F`` and backward ``B`` (``AlignParams``)::

        F[n, j] = C[n, j] + min( F[n-1, j-d] + a(d),  B[n-1, j-d] + s + a(d)  (0 <= d <= F),
                                 min_k F[n-1, k] + J )
        B[n, j] = C[n, j] + min( B[n-1, j+d] + r d,  F[n-1, j+d] + s + r d  (1 <= d <= B),
                                 B[n-1, j] + a(0) )
        a(0) = pause mu_n,  a(1) = still (1 - mu_n),  a(d >= 2) = a(1) + skip (d - 1)

    with ``F[-1] = (0, inf, ...)``, ``B[-1] = inf``, ``mu = mobility`` (default 1), and
    ``j*(n) = argmin_j min(F[n, j], B[n, j])``. ``cost`` (N, M) gives (N,); a stack
    (R, N, M) of several alignments' costs (references padded with ``inf`` to one
    length, queries padded at the end with any finite cost) gives (R, N) in one pass:
    the same recursion per row of the stack, vectorized across them. ``mobility`` is
    (N,) for one query, or (R, N) for a stack of different queries.
    """
    p = params or AlignParams()
    batch = cost[None] if cost.ndim == 2 else cost
    r, n_q, m = batch.shape
    out = np.zeros((r, n_q), dtype=np.int64)
    if n_q == 0 or m == 0:
        return out[0] if cost.ndim == 2 else out
    n_adv, n_ret = p.max_advance + 1, min(p.max_retreat, m - 1)
    # The two modes are the two planes of one (2, R, M) array, and their entry costs
    # (into F: min(F, B + s); into B: min(B, F + s)) are written into the middle of a
    # buffer padded with inf on both sides, so that the d-row shifts of the recursion
    # are the rows of a strided view: every transition of a step is one array operation.
    pad = max(n_adv - 1, n_ret, 1)
    buf = np.full((2, r, pad + m + pad), np.inf)
    into = buf[:, :, pad:pad + m]
    _, s_ref, s_col = buf.strides
    f_shift = np.lib.stride_tricks.as_strided(  # f_shift[d, :, j] = into_F[:, j - d]
        buf[0, :, pad:], (n_adv, r, m), (-s_col, s_ref, s_col), writeable=False)
    b_shift = np.lib.stride_tricks.as_strided(  # b_shift[d - 1, :, j] = into_B[:, j + d]
        buf[1, :, pad + 1:], (n_ret, r, m), (s_col, s_ref, s_col), writeable=False)
    retreat = (p.retreat_cost * np.arange(1, n_ret + 1))[:, None, None]
    least = np.minimum.reduce  # the ufunc itself: no wrapper per call in the loop
    mob = np.ones((r, n_q)) if mobility is None else np.broadcast_to(
        np.clip(mobility, 0.0, 1.0), (r, n_q))
    adv = np.empty((n_q, n_adv, r, 1))  # a(d) of every step and row of the stack
    adv[:, 0, :, 0] = p.pause_cost * mob.T
    adv[:, 1:, :, 0] = (p.still_cost * (1.0 - mob.T))[:, None, :] \
        + p.skip_cost * np.arange(n_adv - 1)[None, :, None]
    pauses = adv[:, 0]
    cur, nxt = np.full((2, r, m), np.inf), np.empty((2, r, m))
    cur[0, :, 0] = 0.0
    swapped = np.empty((2, r, m))
    for n in range(n_q):
        np.add(cur[::-1], p.switch_cost, out=swapped)
        np.minimum(cur, swapped, out=into)
        new_f, new_b = nxt[0], nxt[1]
        least(f_shift + adv[n], axis=0, out=new_f)
        np.minimum(new_f, least(cur[0], axis=1, keepdims=True) + p.jump_cost, out=new_f)
        np.add(cur[1], pauses[n], out=new_b)
        if n_ret:
            np.minimum(new_b, least(b_shift + retreat, axis=0), out=new_b)
        nxt += batch[:, n]
        out[:, n] = least(nxt, axis=0).argmin(axis=1)
        cur, nxt = nxt, cur
        if n % 64 == 63:  # only differences matter: keep the magnitudes small
            low = least(least(cur, axis=0), axis=1)
            cur -= np.where(np.isfinite(low), low, 0.0)[None, :, None]
    return out[0] if cost.ndim == 2 else out


def monotone_map(cost: np.ndarray, max_advance: int = 4) -> np.ndarray:
    """Whole-sequence monotone DTW path: for each query row ``n`` the reference row it
    maps to, from ``(0, 0)`` to ``(N-1, M-1)``, advancing 0..``max_advance`` reference
    rows per query row (plain DTW: used between expert demonstrations only)."""
    n_q, m = cost.shape
    if n_q == 0 or m == 0:
        return np.zeros(n_q, dtype=np.int64)
    back = np.zeros((n_q, m), dtype=np.int8)
    prev = np.full(m, np.inf)
    prev[0] = cost[0, 0]
    for n in range(1, n_q):
        best = prev.copy()
        arg = np.zeros(m, dtype=np.int8)
        for d in range(1, max_advance + 1):
            if d >= m:
                break
            cand = np.full(m, np.inf)
            cand[d:] = prev[:m - d]
            better = cand < best
            best[better] = cand[better]
            arg[better] = d
        back[n] = arg
        prev = best + cost[n]
    path = np.zeros(n_q, dtype=np.int64)
    j = m - 1 if np.isfinite(prev[m - 1]) else int(np.argmin(prev))
    for n in range(n_q - 1, -1, -1):
        path[n] = j
        j -= int(back[n, j])
    return path
