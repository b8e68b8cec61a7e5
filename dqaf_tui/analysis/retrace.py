"""Retraces (backtracking) in an arm trajectory, found without any reference.

A *retrace*: the operator goes back along the last ``L`` seconds of their arm motion
``A`` (revisiting their own recent poses in reverse order, at their own speed), then does
``A`` forward again and carries on: ``A -> reverse(A) -> A``. Normal pick motions have
at most the first half of that: a reach then a retract, a lift then a put-down is one
reverse pass, never followed by ``A`` again. The detector looks at the episode's own
arm trajectory only (no expert reference, no semantics).

**Grid.** ``x_k`` (rows ``k = 0..K-1``, ``d`` arm joints, rad): the causal 0.1 s box
average of ``alignment.resample`` followed by a ``[1, 2, 1] / 4`` smoothing along time
(all-NaN columns dropped). Row ``k`` stands for time ``(k - 1/2) dt``; ``x(p)`` at a
fractional row is the linear interpolation. The smoothing zeroes the 5 Hz band (a
jitter that alternates row by row is its own mirror image around every row) and halves
2.5 Hz; retraces last seconds. On the real episodes it lowers the cost of injected
retraces by ~20 % and the winding (below) of their revisited stretch from 2.83 to 2.53
at most: tracking jitter adds path length and mismatch, not motion.

**Stage 1, the way back.** For every turn row ``k``, back length ``L`` (rows, 1.5-3 s)
and speed ``r`` (the way back's speed relative to the original motion)::

    rho_b^2(k, L, r) = sum_o |x_(k+o) - x(k - r o)|^2 / sum_o |x(k - r o) - x_k|^2,
                       o = s, 2s, ... <= L / r      (s = step_rows)

the way back against the reversed past, relative to what "holding the turn pose" would
leave: 0 for an exact retrace, about 1 or more when the arm did something else. The
ratio is scale-free (the mismatch against the displacement covered) and, unlike a mean
residual over time, not diluted by holding still: a hold at the turn pose adds to
neither sum. ``r_1(k, L)`` = argmin over the speed grid. With it the reach and the
winding of the revisited stretch::

    D(k, L) = max_(0 <= j <= L) |x_(k-j) - x_k|            (rad, ``Retrace.distance``)
    W(k, L) = sum_(j=1..L) |x_(k-j+1) - x_(k-j)| / D(k, L)

A candidate has ``D >= min_distance`` (a real motion, not tracking noise),
``W <= max_winding`` (one motion, not an oscillation in place), ``rho_b <= max_cost``,
and ``rho_b`` no larger than at the turn rows ``k +- 1`` (same ``L``).

**Stage 2, the redo.** The way back ends at ``k_1 = k + L / r_1``; for each redo speed
``r_2`` on the grid::

    rho_f^2 = sum_m |x_m - x(k - L + r_2 (m - k_1))|^2
              / sum_m |x(k - L + r_2 (m - k_1)) - x_(k-L)|^2,
              rows k_1 < m <= k_1 + L / r_2, every step_rows-th row

the redo against the original motion, relative to holding the pose it starts from.
``cost = max(rho_b, min_r2 rho_f)``; a retrace is a candidate with ``cost <=
max_cost``. Overlapping detections: the lowest cost wins.

**Contract.** :func:`find_retraces` returns the retraces in time order, each with
``t_start = (k - 1/2) dt`` (the turn back), ``t_turn = (k_1 - 1/2) dt`` (where it turns
forward again), ``t_end = t_turn + L dt / r_2`` (end of the redo), seconds from the
first sample; ``back_s = L dt``; ``distance = D`` (rad, norm over the arm joints);
``speed_back = r_1``, ``speed_forward = r_2``; ``cost`` as above (dimensionless). Both
passes must lie inside the recording: a redo cut off by its end is not reported. Pure:
no state, no I/O. NaN: an all-NaN column is ignored, gaps hold the previous value;
fewer than 2 s of samples (or no finite arm column) gives ``[]``.

**Computation.** All distances come from a band ``b[a, j] = |x_a - x_(a-j)|^2``, ``j <=
2 L_max / r_min + 2`` (blocked Gram products), and the identity ``|y - x(p)|^2 = (1-w)
|y - x_i|^2 + w |y - x_(i+1)|^2 - w (1-w) |x_(i+1) - x_i|^2`` (``i = floor(p)``, ``w =
p - i``). For an integer turn row every stage-1 term lies at an offset from ``k`` that
does not depend on ``k``: in the transposed band each term is one contiguous run for
all turn rows, and cumulative sums give all back lengths at once. Stage 2 runs on the few candidates
only (none on the clean real episodes, ~30 around an injected retrace). Measured (one
core of a shared 2-CPU container, numpy, best of 30 runs): 1.7-3.2 ms for a 10-16 s real
episode, 2.3-2.5 ms per 15 s clean and 2.8-3.1 ms per 15 s with a retrace in it; 13-15
ms for a 60 s trajectory, 26-30 ms for 120 s: time and memory grow linearly with the
duration (the band is ``K x 105`` floats, stage 1 ``K x 266`` and ``K x 17 x 16``).

**Constants** (:class:`RetraceConfig`), measured on the 12 real G1 Inspire pick
episodes (``g1_inspire_pick_bottle``, arm command), clean and with retraces injected by
``tests/defects_real.retrace`` (2.25 s back, speeds (0.7, 1.3), (1.3, 0.7), (1.0, 1.0),
1-2 Hz wobble of 0.015 rad per joint) at 13 positions (0.2-0.8 of the duration) each:

- ``max_cost = 0.35``: on the clean episodes the lowest cost of any way back with its
  redo is 0.72-1.22 (the measured state: 0.78-1.27), so none is reported; the 453
  injected retraces found cost 0.07 median where the arm had moved more than 0.5 rad,
  0.20 median and 0.31 at most where it had moved 0.1-0.2 rad: the wobble (0.028 rad
  RMS in norm) against the motion. Synthetic (``tests/unit/test_retrace.py``): a retrace of
  a 0.86 rad reach with that wobble costs ~0.05; a reach-grasp-lift-put down-retract
  with holds of 0.3-3 s costs at least 0.47.
- ``min_distance = 0.12`` rad: just above the reach of the stillest 1.5-3 s of every
  real episode (0.02-0.11 rad; the idle command drifts ~0.001 rad per joint per step):
  noise never qualifies. The 9 of 462 injections missed are those where the arm had
  moved less than 0.09 rad in the 2.25 s before.
- ``max_winding = 3.0``: the revisited stretch of the injected retraces winds at most
  2.53; an oscillation of ``f`` Hz over ``L`` s winds about ``2 f L``, so shaking or
  wiping at 1.25 Hz or faster is never a retrace (1 Hz strokes over 1.5 s can be).
- ``min_back_s, max_back_s = 1.5, 3.0``: the retraces of interest revisit 2-2.5 s; a
  shorter reversal is a correction, not a redo.
- ``min_speed, max_speed, speed_step = 0.6, 1.4, 0.05``: the 0.7-1.3x of a retrace with
  half a step to spare; a 0.1 step raises the injected costs by ~0.01.
- ``step_rows = 2``: the passes are compared every 0.2 s; comparing every row changes
  the costs by less than 0.005 and takes 1.6 times as long.
- ``dt = 0.1`` s: the grid of ``alignment.py``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from dqaf_tui.analysis.alignment import resample


@dataclass(frozen=True)
class RetraceConfig:
    """The detector's constants (module docstring: what each is and why they are set so).

    ``dt`` grid step (s); ``min_back_s``/``max_back_s`` how much of the past a retrace
    revisits (s); ``min_speed``/``max_speed``/``speed_step`` the grid of speed ratios of
    either pass; ``step_rows`` compare every n-th grid row; ``min_distance`` (rad) the
    least reach of the revisited motion; ``max_winding`` its greatest path length over
    reach; ``max_cost`` the greatest relative mismatch of either pass.
    """

    dt: float = 0.1
    min_back_s: float = 1.5
    max_back_s: float = 3.0
    min_speed: float = 0.6
    max_speed: float = 1.4
    speed_step: float = 0.05
    step_rows: int = 2
    min_distance: float = 0.12
    max_winding: float = 3.0
    max_cost: float = 0.35

    def __post_init__(self) -> None:
        if not (self.dt > 0 and 0 < self.min_back_s <= self.max_back_s
                and 0 < self.min_speed <= 1.0 <= self.max_speed and self.speed_step > 0
                and self.step_rows >= 1 and self.min_distance > 0
                and self.max_winding >= 1.0 and self.max_cost > 0):
            raise ValueError(f"inconsistent retrace constants: {self}")


@dataclass(frozen=True)
class Retrace:
    """One retrace: the way back ``[t_start, t_turn)``, the redo ``[t_turn, t_end)``.

    Times in seconds from the first sample; ``back_s`` seconds of the past were
    revisited; ``distance`` (rad, norm over the arm joints) is how far from the turning
    pose the revisited poses reach; ``speed_back`` and ``speed_forward`` are the speeds
    of the way back and of the redo relative to the original motion; ``cost`` is the
    worse of the two passes' relative mismatch (0 = exact, 1 = no better than holding
    still); ``detail`` says it in words.
    """

    t_start: float
    t_turn: float
    t_end: float
    back_s: float
    distance: float
    speed_back: float
    speed_forward: float
    cost: float
    detail: str


def _grid(t: np.ndarray, arms: np.ndarray, dt: float) -> np.ndarray:
    """The arm trajectory on the detector's grid (K, d), columns centred.

    ``resample`` (causal box average), then a ``[1, 2, 1] / 4`` smoothing along time;
    all-NaN columns are dropped, a column's leading NaN rows take its first value.
    """
    x = resample(t, arms, dt)
    x = x[:, np.isfinite(x).any(axis=0)]
    for c in range(x.shape[1]):
        col = x[:, c]
        bad = ~np.isfinite(col)
        if bad.any():
            col[bad] = col[int(np.argmax(~bad))]
    if len(x) >= 3:
        x = np.vstack([x[:1], x, x[-1:]])
        x = 0.25 * x[:-2] + 0.5 * x[1:-1] + 0.25 * x[2:]
    return x - x.mean(axis=0)


def _band(x: np.ndarray, lags: int) -> np.ndarray:
    """``b[a, j] = |x_a - x_(a-j)|^2`` for ``0 <= j <= lags`` (0 where ``a < j``)."""
    n = np.einsum("ij,ij->i", x, x)
    out = np.zeros((len(x), lags + 1))
    block = 512
    for a0 in range(0, len(x), block):
        a1, b0 = min(len(x), a0 + block), max(0, a0 - lags)
        d2 = n[a0:a1, None] + n[None, b0:a1] - 2.0 * (x[a0:a1] @ x[b0:a1].T)
        col = np.arange(a0, a1)[:, None] - np.arange(lags + 1)[None, :] - b0
        got = np.take_along_axis(d2, np.maximum(col, 0), axis=1)
        out[a0:a1] = np.where(col >= 0, np.maximum(got, 0.0), 0.0)
    return out


@dataclass(frozen=True)
class _WayBack:
    """Stage 1 per turn row ``ks[i]`` and back length ``lens[l]`` (grid rows), (T, L):
    the best speed ``r``, its relative mismatch ``rho``, the reach ``D`` and the winding
    of the revisited stretch."""

    ks: np.ndarray
    speed: np.ndarray
    rho: np.ndarray
    reach: np.ndarray
    winding: np.ndarray


@dataclass(frozen=True)
class _Layout:
    """What stage 1 gathers, the same for every trajectory of one configuration: per
    (speed, row) pair ``p`` (``R`` in all) the weights ``w``, ``v = 1 - w`` and ``wv = w
    v`` (float32, as columns (R, 1)); where each term lies from a turn row ``k`` in the
    band, as a lag (band column) and a row ahead of ``k`` in the padded band, for the
    numerator's ``b[k + o, o - c]``, the denominator's ``b[k, -c]`` and the term between
    the past rows ``b[k + c + 1, 1]`` (``lag`` and ``ahead``, (3, R)); the
    cumulative-sum rows ``starts`` (S, 1) and ``ends`` (S, L) that sum each speed's
    first ``cnt`` pairs; ``reach_s`` (S, L) the rows ``L / r`` the way back takes, and
    its least value ``reach_min``."""

    w: np.ndarray
    v: np.ndarray
    wv: np.ndarray
    lag: np.ndarray
    ahead: np.ndarray
    starts: np.ndarray
    ends: np.ndarray
    reach_s: np.ndarray
    reach_min: float


@lru_cache(maxsize=8)
def _layout(speeds: tuple[float, ...], lens: tuple[int, ...], step: int, pad: int,
            ) -> _Layout:
    sp, ln = np.asarray(speeds), np.asarray(lens)
    l_max = int(ln[-1])
    counts = [int(l_max / (r * step) + 1e-9) for r in sp]
    rr = np.repeat(sp, counts)
    oo = np.concatenate([np.arange(1, n + 1) * step for n in counts])
    starts = np.concatenate([[0], np.cumsum(counts)])[:-1, None]
    c = np.floor(-rr * oo + 1e-9).astype(np.int64)
    w64 = -rr * oo - c
    lag = np.stack([oo - c, -c, np.ones_like(c)])         # numerator, denominator, between
    ahead = np.stack([pad + oo, np.full_like(c, pad), pad + c + 1])
    w, v = w64.astype(np.float32)[:, None], (1.0 - w64).astype(np.float32)[:, None]
    cnt = np.floor(ln[None, :] / (sp[:, None] * step) + 1e-9).astype(np.int64)
    reach_s = ln[None, :] / sp[:, None]
    out = _Layout(w, v, w * v, lag, ahead, starts, starts + cnt, reach_s,
                  float(reach_s.min()))
    for a in (out.w, out.v, out.wv, out.lag, out.ahead, out.starts, out.ends, out.reach_s):
        a.setflags(write=False)
    return out


def _way_back(bp: np.ndarray, pad: int, n_rows: int, lens: np.ndarray,
              speeds: np.ndarray, step: int) -> _WayBack:
    """Stage 1 for every integer turn row at once (module docstring).

    ``bp`` is the band with ``pad`` zero rows in front (and enough behind). For an
    integer turn row ``k`` the rows compared, ``k + o`` and ``k + c`` with ``c =
    floor(-r o)``, lie at offsets from ``k`` that do not depend on ``k``: in the
    transposed band ``bt[j, a] = b[a, j]`` (float32) the term of a (speed, row) pair for
    the turn rows ``k0..k1`` is one contiguous run of a band column, so each gather takes
    whole runs (:class:`_Layout`, the pairs along the rows of the result and the turn
    rows along its columns); the numerator's and the denominator's terms are gathered
    and summed together. Turn rows where no way back fits before the recording's end
    (``k + L / r > K - 1`` for every ``L`` and ``r``) are left out: they have none.
    """
    l_max = int(lens[-1])
    lay = _layout(tuple(speeds.tolist()), tuple(lens.tolist()), step, pad)
    ks = np.arange(int(lens[0]), n_rows - 1)
    ks = ks[ks + lay.reach_min <= n_rows - 1]
    n_len = len(lens)
    if len(ks) == 0:
        empty = np.zeros((0, n_len))
        return _WayBack(ks, empty, empty, empty, empty)
    rows = bp.shape[0]
    bt = np.ascontiguousarray(bp.T, dtype=np.float32)
    runs = sliding_window_view(bt.ravel(), len(ks))     # runs[i] = bt.flat[i:i + T]
    at = lay.lag * rows + lay.ahead + int(ks[0])        # (3, R): the start of each run
    between = lay.wv * runs[at[2]]                                              # (R, T)
    e2 = lay.v * runs[at[:2]]                                                # (2, R, T)
    e2 += lay.w * runs[at[:2] - rows]                   # lag - 1: the column before
    e2 -= between[None]
    acc = np.zeros((2, e2.shape[1] + 1, len(ks)), dtype=np.float32)
    np.cumsum(np.maximum(e2, 0.0, out=e2), axis=1, out=acc[:, 1:])
    sums = acc[:, lay.ends] - acc[:, lay.starts]                           # (2, S, L, T)
    kk = ks[None, None, :]
    fits = (kk >= lens[None, :, None]) & (kk + lay.reach_s[:, :, None] <= n_rows - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        rho2 = np.where(fits & (sums[1] > 0.0), sums[0] / sums[1], np.inf)     # (S, L, T)
    best = np.argmin(rho2, axis=0)                                               # (L, T)
    rho = np.sqrt(np.take_along_axis(rho2, best[None], axis=0)[0])
    back = bp[pad + ks[0]:pad + ks[-1] + 1, :l_max + 1]                         # b[k, j]
    reach = np.sqrt(np.maximum.accumulate(back, axis=1))[:, lens]
    arc = np.concatenate([[0.0], np.cumsum(np.sqrt(bp[pad + 1:pad + n_rows, 1]))])
    path = arc[ks][:, None] - arc[ks[:, None] - np.minimum(lens[None, :], ks[:, None])]
    with np.errstate(divide="ignore", invalid="ignore"):
        winding = np.where(reach > 0.0, path / reach, np.inf)
    return _WayBack(ks, speeds[best.T], rho.T, reach, winding)


def _candidates(wb: _WayBack, cfg: RetraceConfig) -> tuple[np.ndarray, np.ndarray]:
    """Indices ``(turn, length)`` of the way backs that pass stage 1's rules and are a
    local minimum of ``rho`` over the neighbouring turn rows (same length)."""
    rho = wb.rho
    padded = np.full((len(rho) + 2, rho.shape[1]), np.inf, dtype=rho.dtype)  # inf around
    padded[1:-1] = rho
    local = (rho <= padded[:-2]) & (rho <= padded[2:])
    ok = local & (wb.reach >= cfg.min_distance) & (rho <= cfg.max_cost) \
        & (wb.winding <= cfg.max_winding)
    ti, li = np.nonzero(ok)
    return ti, li


def _redo(bp: np.ndarray, pad: int, n_rows: int, k0: np.ndarray, big_l: np.ndarray,
          k1: np.ndarray, speeds: np.ndarray, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Stage 2 for candidate turns ``k0``, back lengths ``big_l`` and way-back ends ``k1``
    (n,): the best redo speed and its relative mismatch (module docstring).

    Row ``m`` after ``k1`` is compared with ``x(p)``, ``p = k0 - L + r (m - k1)`` between
    rows ``i = floor(p)`` and ``i + 1`` (weight ``w = p - i``), and ``x(p)`` with the
    redo's start row ``a = k0 - L``, by the identity ``|y - x(p)|^2 = (1-w) |y - x_i|^2 +
    w |y - x_(i+1)|^2 - w (1-w) |x_(i+1) - x_i|^2``: every term is a band entry.
    """
    width = bp.shape[1]
    flat = bp.ravel()
    n_s = int(big_l.max() / (speeds[0] * step) + 1e-9) + 1
    m = np.floor(k1)[:, None, None] + 1.0 + step * np.arange(n_s)[None, None, :]
    s = m - k1[:, None, None]
    inside = s <= big_l[:, None, None] / speeds[None, :, None] + 1e-9            # (n, R, S)
    a = (k0 - big_l)[:, None, None]
    p = np.clip(a + speeds[None, :, None] * s, 0.0, n_rows - 1.0)
    i = np.floor(p).astype(np.int64)
    w = p - i
    m = m.astype(np.int64)
    lag = np.minimum(m - i, width - 1)
    at_m = (m + pad) * width
    at_i = (i + pad) * width
    between = w * (1.0 - w) * flat[at_i + width + 1]
    num = (1.0 - w) * flat[at_m + lag] + w * flat[at_m + lag - 1] - between
    den = (1.0 - w) * flat[at_i + (i - a)] + w * flat[at_i + width + (i + 1 - a)] - between
    num = np.where(inside, np.maximum(num, 0.0), 0.0).sum(axis=2)
    den = np.where(inside, np.maximum(den, 0.0), 0.0).sum(axis=2)
    fits = k1[:, None] + big_l[:, None] / speeds[None, :] <= n_rows - 1 + 1e-9
    with np.errstate(divide="ignore", invalid="ignore"):
        rho2 = np.where(fits & (den > 0.0), num / den, np.inf)
    best = np.argmin(rho2, axis=1)
    return speeds[best], np.sqrt(rho2[np.arange(len(k0)), best])


def find_retraces(t: np.ndarray, arms: np.ndarray,
                  config: RetraceConfig | None = None) -> list[Retrace]:
    """The retraces of one arm trajectory, in time order (module docstring).

    ``t`` (N,) s, ``arms`` (N, d) joint positions in rad (NaN = missing). Fewer than 2 s
    of samples, or no arm column with a finite value: ``[]``.
    """
    cfg = config or RetraceConfig()
    t = np.asarray(t, dtype=np.float64)
    if len(t) < 2 or t[-1] - t[0] < 2.0:
        return []
    x = _grid(t, np.asarray(arms, dtype=np.float64), cfg.dt)
    n_rows = len(x)
    n_speeds = round((cfg.max_speed - cfg.min_speed) / cfg.speed_step) + 1
    speeds = np.linspace(cfg.min_speed, cfg.max_speed, n_speeds)
    lens = np.arange(round(cfg.min_back_s / cfg.dt), round(cfg.max_back_s / cfg.dt) + 1)
    l_max = int(lens[-1])
    u_max = int(l_max / speeds[0] + 1e-9) + 1
    if x.shape[1] == 0 or n_rows < lens[0] + 2:
        return []
    lags = 2 * u_max + 2
    pad = l_max + 2
    bp = np.vstack([np.zeros((pad, lags + 1)), _band(x, lags),
                    np.zeros((u_max + cfg.step_rows + 2, lags + 1))])
    wb = _way_back(bp, pad, n_rows, lens, speeds, cfg.step_rows)
    ti, li = _candidates(wb, cfg)
    if len(ti) == 0:
        return []
    k0, big_l, r1 = wb.ks[ti], lens[li], wb.speed[ti, li]
    k1 = k0 + big_l / r1
    r2, rho_f = _redo(bp, pad, n_rows, k0, big_l, k1, speeds, cfg.step_rows)
    cost = np.maximum(wb.rho[ti, li], rho_f)
    good = np.nonzero(cost <= cfg.max_cost)[0]

    out: list[Retrace] = []
    for g in good[np.argsort(cost[good], kind="stable")]:
        a = (k0[g] - 0.5) * cfg.dt
        turn = (k1[g] - 0.5) * cfg.dt
        b = turn + big_l[g] / r2[g] * cfg.dt
        if any(a < z.t_end and z.t_start < b for z in out):
            continue
        back, d = big_l[g] * cfg.dt, wb.reach[ti[g], li[g]]
        out.append(Retrace(
            t_start=round(float(a), 3), t_turn=round(float(turn), 3), t_end=round(float(b), 3),
            back_s=round(float(back), 3), distance=round(float(d), 4),
            speed_back=round(float(r1[g]), 3), speed_forward=round(float(r2[g]), 3),
            cost=round(float(cost[g]), 4),
            detail=(f"at {a:.1f} s the arms went back over their last {back:.1f} s "
                    f"(up to {d:.2f} rad from the turning pose) at {r1[g]:.2f}x, then "
                    f"redid that motion at {r2[g]:.2f}x until {b:.1f} s (mismatch "
                    f"{cost[g]:.0%} of the motion)")))
    return sorted(out, key=lambda z: z.t_start)
