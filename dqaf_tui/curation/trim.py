"""The rows an idle-end trim keeps.

The report's ``trim`` block (``report.Trim``, from the idle ends of
``analysis/metrics/idle_ends.py``) says how many seconds to cut at each end:
``cut_start_s`` and ``cut_end_s``; the kept span is ``[cut_start_s, duration_s -
cut_end_s]`` with ``duration_s = t[N-1] - t[0] + 1/fps``. A row ``i`` is kept when its
whole period lies in that span::

    cut_start_s <= t_i   and   t_i + 1/fps <= duration_s - cut_end_s
    (i.e. t_i <= t[N-1] - cut_end_s)

with ``t`` counted from the first row and a tolerance of 1 microsecond (the report
rounds to milliseconds). Without a trim, every row is kept.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

TOLERANCE_S = 1e-6


@dataclass(frozen=True)
class Span:
    """Rows ``[start, stop)`` of an episode of ``n`` rows are kept."""

    start: int
    stop: int
    n: int

    @property
    def kept(self) -> int:
        return max(0, self.stop - self.start)

    @property
    def cut_start(self) -> int:
        return self.start

    @property
    def cut_end(self) -> int:
        return self.n - self.stop


def kept_span(t: np.ndarray, cut_start_s: float = 0.0, cut_end_s: float = 0.0) -> Span:
    """The kept rows of an episode whose row times are ``t`` (module docstring)."""
    n = len(t)
    if n == 0:
        return Span(0, 0, 0)
    rel = np.asarray(t, dtype=np.float64) - float(t[0])
    lo = max(0.0, float(cut_start_s)) - TOLERANCE_S
    hi = float(rel[-1]) - max(0.0, float(cut_end_s)) + TOLERANCE_S
    start = int(np.searchsorted(rel, lo, side="left"))
    stop = int(np.searchsorted(rel, hi, side="right"))
    return Span(start, max(start, stop), n)
