"""Subscores, the quality score q in [0, 10] and the verdict (``method.md``).

- Telemetry subscore of metric k: ``phi(m, theta, w) = clip(1 - (m - theta) / w, 0, 1)``
  (1 at or below the threshold, 0 one spread beyond it). An episode is as good as its
  worst moment: ``phi_k = min(phi(m_k, theta_k, w_k), min_j phi(m_kj, theta_k^seg,
  w_k^seg))`` over the episode-level value and every segment's value, so a 3 s burst
  of chatter in a 40 s episode lowers the score instead of vanishing in the average.
  An undefined metric (None) does not take part.
- Semantic subscore (requirement R2), with a trace: ``phi_sem = c * r`` where
  ``c = clip(p_final / 100, 0, 1)`` is how much of the plan was completed and
  ``r = max(0, 1 - D / 100)`` penalizes regressions, ``D`` being the total of the
  progress drops along the trace in points (a monotone trace has ``r = 1``).
- ``q = 10 * sum(w_k phi_k) / sum(w_k)``; telemetry weights 1 each by default, the
  semantic subscore weight 2 (completing the task matters as much as two telemetry
  aspects); task files may override ``[analysis.weights]``.
- Verdict: ``pass`` when major errors <= 3 (a task may set another limit:
  ``[analysis].max_major_for_pass``) and, with a trace, the plan was completed.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np

from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.thresholds import Level
from dqaf_tui.report import SemanticUpdate
from dqaf_tui.task import MAX_MAJOR_FOR_PASS

#: Each metric's weight (its ``weight``), and the semantic subscore's.
DEFAULT_WEIGHTS = {**{name: m.weight for name, m in METRICS.items()}, "semantic": 2.0}
PLAN_COMPLETE_PROGRESS = 90.0


def subscore(value: float | None, theta: float, spread: float) -> float | None:
    """``clip(1 - (m - theta) / w, 0, 1)``, None for an undefined value."""
    if value is None or not np.isfinite(value):
        return None
    return float(np.clip(1.0 - (value - theta) / max(spread, 1e-12), 0.0, 1.0))


def metric_subscore(episode_value: float | None, segment_values: np.ndarray,
                    episode_level: Level, segment_level: Level) -> float | None:
    """``min`` of the episode-level subscore and every segment's (module docstring)."""
    phis = [subscore(episode_value, episode_level.theta, episode_level.spread)]
    seg = np.asarray(segment_values, dtype=np.float64)
    seg = seg[np.isfinite(seg)]
    if seg.size:
        phis.append(subscore(float(seg.max()), segment_level.theta, segment_level.spread))
    defined = [p for p in phis if p is not None]
    return min(defined) if defined else None


def semantic_subscore(trace: Sequence[SemanticUpdate]) -> float | None:
    """``c * r`` (module docstring); None without a trace."""
    if not trace:
        return None
    p = np.asarray([u.progress for u in trace], dtype=np.float64)
    completion = float(np.clip(p[-1] / 100.0, 0.0, 1.0))
    drops = float(-np.minimum(np.diff(p), 0.0).sum()) if p.size > 1 else 0.0
    return completion * max(0.0, 1.0 - drops / 100.0)


def weighted_score(subscores: Mapping[str, float | None],
                   weights: Mapping[str, float]) -> float:
    """``10 * sum(w phi) / sum(w)`` over defined subscores (10 when none is defined)."""
    num = den = 0.0
    for k, phi in subscores.items():
        if phi is None:
            continue
        w = float(weights.get(k, 1.0))
        num += w * phi
        den += w
    return round(10.0 * num / den, 3) if den > 0 else 10.0


def plan_completed(trace: Sequence[SemanticUpdate], plan_len: int) -> bool | None:
    """True when the final update reached the last subtask with progress >= 90."""
    if not trace:
        return None
    last = trace[-1]
    return last.progress >= PLAN_COMPLETE_PROGRESS and (plan_len <= 0 or last.subtask >= plan_len)


def verdict(major: int, completed: bool | None, max_major: int = MAX_MAJOR_FOR_PASS
            ) -> Literal["pass", "fail"]:
    """``pass`` when at most ``max_major`` major errors (the paper's 3, or the task's
    ``[analysis].max_major_for_pass``) and the plan was not left incomplete."""
    return "pass" if major <= max_major and completed is not False else "fail"
