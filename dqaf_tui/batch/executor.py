"""Where a batch's per-episode work runs: one choice for every command that assesses
many episodes (``analyze``, and the refresh of ``report``/``validate``/``export``).

- ``local`` (default): this process, or forked workers (``batch.forked``: ``jobs``).
- ``ray``: Ray tasks on a cluster (``ray_address``) or on a local Ray
  (``batch.on_ray``; ``jobs``: its CPUs, or the tasks in flight on a cluster's).

Either way the results come back to the caller in input order, the same reports; the
caller alone writes them (files, store).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from dqaf_tui.batch.chunks import Result
from dqaf_tui.batch.forked import assess_handles
from dqaf_tui.session import Session

if TYPE_CHECKING:
    from dqaf_tui.handles import Handle

ExecutorKind = Literal["local", "ray"]
EXECUTORS: tuple[ExecutorKind, ...] = ("local", "ray")


@dataclass(frozen=True)
class Executor:
    """An executor choice (module docstring). ``jobs`` 0: the default of each kind."""

    kind: ExecutorKind = "local"
    jobs: int = 0
    ray_address: str | None = None

    def check(self) -> Executor:
        """This executor, if it can run here: the Ray executor without Ray installed is
        a one-line DqafError that says how to install it (found without importing it)."""
        if self.kind == "ray":
            import importlib.util

            from dqaf_tui.batch.on_ray import missing_ray

            if importlib.util.find_spec("ray") is None:
                raise missing_ray()
        return self

    def assess(self, session: Session, handles: Sequence[Handle]) -> Iterator[Result]:
        """The result of every handle, in input order. The local executor's workers
        are forked before this returns (anything the caller starts later is not in
        them); the Ray executor imports Ray now and joins or starts it at the first
        result."""
        if self.kind == "ray":
            from dqaf_tui.batch.on_ray import assess_on_ray

            return assess_on_ray(session, handles, address=self.ray_address,
                                 workers=self.jobs)
        return assess_handles(session, handles, self.jobs)
