"""Which expert episodes serve as references for kinematic progress (``calibrate``).

One reference makes progress brittle: an operator whose path or pace differs from that
one demonstration is misread. With ``N`` experts, ``calibrate`` keeps ``K`` (default 3,
``--references``) representative ones, the medoids of the experts under the alignment
distance:

    d(a, b) = (m(a -> b) + m(b -> a)) / 2,
    m(a -> b) = mean over the rows n of a of C[n, p(n)]

with ``C`` the RMS z-distance between grid rows (``alignment.local_costs``, features
and normalization of ``progress.KinematicProgress`` fitted on all the experts) and
``p`` the monotone DTW path of ``a`` onto ``b`` (``alignment.monotone_map``). The
medoids are chosen greedily: first the expert with the least total distance to the
others (the most typical: it comes first, so its timeline is the one the captions
describe when the task names none), then each next one where it most lowers
``sum_e min_{r chosen} d(e, r)``. Ties go to the earlier expert, so the choice is
deterministic.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from dqaf_tui.analysis import alignment as al
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.episode import Episode
from dqaf_tui.task import Task


def _mean_path_cost(a: np.ndarray, b: np.ndarray) -> float:
    c = al.local_costs(a, b)
    path = al.monotone_map(c)
    return float(c[np.arange(len(a)), path].mean())


def distances(episodes: Sequence[Episode]) -> np.ndarray:
    """``(N, N)`` symmetric alignment distances between the episodes (module doc)."""
    kp = KinematicProgress(episodes, Task(name="references"), anomaly_cost=1.0)
    z = kp.normalized_references
    n = len(z)
    d = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            d[i, j] = d[j, i] = 0.5 * (_mean_path_cost(z[i], z[j]) +
                                       _mean_path_cost(z[j], z[i]))
    return d


def medoids(d: np.ndarray, k: int, first: int | None = None) -> list[int]:
    """Greedy ``k`` medoids of the distance matrix ``d`` (module docstring); ``first``
    forces the first one (the task's own captioned reference)."""
    n = len(d)
    k = max(0, min(k, n))
    if k == 0:
        return []
    chosen = [int(np.argmin(d.sum(axis=1))) if first is None else first]
    while len(chosen) < k:
        nearest = d[:, chosen].min(axis=1)
        gains = [(np.minimum(nearest, d[:, c]).sum(), c) for c in range(n) if c not in chosen]
        chosen.append(min(gains)[1])
    return chosen


def choose(episodes: Sequence[Episode], k: int, first: int | None = None) -> list[Episode]:
    """The ``k`` medoid episodes, the most typical (or ``first``) first."""
    eps = [e for e in episodes if e.n_frames > 1]
    if len(eps) <= 1:
        return list(eps)
    idx = None if first is None else eps.index(episodes[first])
    return [eps[i] for i in medoids(distances(eps), k, idx)]
