"""Assessing many episodes at once: the results of every episode handle in input order
(its report, or a :class:`~dqaf_tui.report.ReadFailure` naming it), the same wherever
the work runs.

- ``batch.chunks``: the work itself, chunk by chunk (read, then ``assess_many``).
- ``batch.forked``: the local executor, in this process or forked workers.
- ``batch.on_ray``: the Ray executor (optional extra, imported only when chosen).
- ``batch.executor``: the one choice between them (:class:`Executor`).
"""

from __future__ import annotations

from dqaf_tui.batch.chunks import CHUNK, Result
from dqaf_tui.batch.executor import EXECUTORS, Executor, ExecutorKind
from dqaf_tui.batch.forked import (
    MAX_JOBS,
    PARALLEL_FROM,
    assess_handles,
    available_cpus,
    default_jobs,
)

__all__ = ["CHUNK", "EXECUTORS", "MAX_JOBS", "PARALLEL_FROM", "Executor", "ExecutorKind",
           "Result", "assess_handles", "available_cpus", "default_jobs"]
