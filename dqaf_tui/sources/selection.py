"""A subset of a LeRobot dataset's episodes, chosen by ``episode_index`` (``--episodes``).

Grammar (whitespace around numbers, ``-`` and ``,`` is ignored)::

    selection := item ("," item)*
    item      := N            one episode
               | A "-" B      A to B inclusive, A <= B
               | A "-"        A to the dataset's last episode
    N, A, B   := [0-9]+       an episode_index (decimal, >= 0)

e.g. ``0-5,9``, ``3``, ``6-``. Anything else (``5-2``, ``x``, an empty text or item,
``-3``, ``1.5``) is a :class:`UsageError` naming the text and the offending item.
Overlapping items are allowed and merged: each episode is selected once.

Contract of :func:`select_episodes` (the one filter every command applies to the
handles that ``discover`` found under one command-line path):

- Handles of a LeRobot dataset (``format`` LeRobot, ``index`` = ``episode_index``) are
  kept when selected, in the dataset's order (index order, not the order typed).
  Each dataset found under the path is filtered by its own ``episode_index``.
- Every index the selection names must exist in each dataset: an index it does not
  have is a :class:`UsageError` (exit 2) naming the missing indices and the dataset's
  episodes, and nothing is selected (``0-20`` on a 12-episode dataset is refused, not
  cut to ``0-11``). An open item ``A-`` needs at least one episode ``>= A``.
- A handle that is not an episode of a LeRobot dataset (an xr_teleoperate episode
  folder, an ``.mcap`` file) is a :class:`UsageError`: the selection applies to
  datasets only (name those episodes' paths instead).
- A dataset whose metadata cannot be read (a handle without an index) is passed
  through, so that its read error is reported as without a selection.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, TypeVar

from dqaf_tui.episode import SourceFormat
from dqaf_tui.errors import UsageError

OPTION = "--episodes"
_ITEM = re.compile(r"([0-9]+)(?:\s*(-)\s*([0-9]+)?)?")


@dataclass(frozen=True)
class EpisodeSelection:
    """Parsed ``--episodes``: ``text`` as typed, ``ranges`` disjoint, sorted and merged
    ``(first, last)`` pairs, ``last`` None for an open range (to the last episode)."""

    text: str
    ranges: tuple[tuple[int, int | None], ...]

    def __contains__(self, index: object) -> bool:
        return isinstance(index, int) and any(
            a <= index and (b is None or index <= b) for a, b in self.ranges)

    def missing(self, available: Collection[int]) -> list[tuple[int, int | None]]:
        """The selected indices not in ``available``, as ``(first, last)`` ranges
        (``(A, None)``: an open item ``A-`` with no episode from ``A`` on)."""
        have = sorted(set(available))
        out: list[tuple[int, int | None]] = []
        for a, b in self.ranges:
            if b is None:
                if not have or have[-1] < a:
                    out.append((a, None))
                continue
            lo = a
            for i in have:
                if i > b:
                    break
                if i >= lo:
                    if i > lo:
                        out.append((lo, i - 1))
                    lo = i + 1
            if lo <= b:
                out.append((lo, b))
        return out

    def __str__(self) -> str:
        return format_ranges(self.ranges)


def parse_selection(text: str) -> EpisodeSelection:
    """The selection ``text`` names (module docstring); :class:`UsageError` otherwise."""
    bad = f"invalid episode selection {text.strip()!r}"
    if not text.strip():
        raise UsageError(f"{bad}: empty (expected episode indices and ranges, e.g. 0-5,9)")
    ranges: list[tuple[int, int | None]] = []
    for raw in text.split(","):
        item = raw.strip()
        m = _ITEM.fullmatch(item)
        if m is None:
            what = "an empty item" if not item else f"{item!r} is not N, A-B or A-"
            raise UsageError(f"{bad}: {what} (expected episode indices and ranges, "
                             "e.g. 0-5,9)")
        a = int(m.group(1))
        b: int | None = a if m.group(2) is None else (
            None if m.group(3) is None else int(m.group(3)))
        if b is not None and b < a:
            raise UsageError(f"{bad}: range {item!r} ends before it starts")
        ranges.append((a, b))
    return EpisodeSelection(text.strip(), _merge(ranges))


def _merge(ranges: Iterable[tuple[int, int | None]]) -> tuple[tuple[int, int | None], ...]:
    """Disjoint sorted ranges covering the same indices (adjacent ones joined)."""
    out: list[tuple[int, int | None]] = []
    for a, b in sorted(ranges, key=lambda r: r[0]):
        if out:
            pa, pb = out[-1]
            if pb is None:
                continue
            if a <= pb + 1:
                out[-1] = (pa, None if b is None else max(pb, b))
                continue
        out.append((a, b))
    return tuple(out)


def format_ranges(ranges: Iterable[tuple[int, int | None]]) -> str:
    """``[(0, 3), (5, 5), (9, None)]`` -> ``"0-3,5,9-"``."""
    return ",".join(str(a) if a == b else f"{a}-" if b is None else f"{a}-{b}"
                    for a, b in ranges)


def format_indices(indices: Iterable[int]) -> str:
    """``[0, 1, 2, 3, 5]`` -> ``"0-3,5"``."""
    return format_ranges(_merge((i, i) for i in indices))


def _describe(ranges: Iterable[tuple[int, int | None]]) -> str:
    """``[(12, 20), (30, None)]`` -> ``"12-20, 30 or later"``."""
    return ", ".join(f"{a} or later" if b is None else str(a) if a == b else f"{a}-{b}"
                     for a, b in ranges)


class Handle(Protocol):
    """What :func:`select_episodes` reads of an episode handle."""

    @property
    def id(self) -> str: ...

    @property
    def path(self) -> Path: ...

    @property
    def format(self) -> SourceFormat | str: ...

    @property
    def index(self) -> int | None: ...


H = TypeVar("H", bound=Handle)


def select_episodes(handles: Sequence[H], selection: EpisodeSelection | None,
                    path: Path | str | None = None) -> list[H]:
    """The handles ``selection`` keeps (module docstring); all of them without one.

    ``handles``: what ``discover(path)`` returned for one command-line ``path`` (named
    in the messages). Raises :class:`UsageError`.
    """
    if selection is None:
        return list(handles)
    where = path if path is not None else "the given path"
    datasets: dict[Path, list[int]] = {}
    for h in handles:
        if h.format is not SourceFormat.LEROBOT:
            kind = h.format.value if isinstance(h.format, SourceFormat) else str(h.format)
            raise UsageError(f"{OPTION} selects episodes of LeRobot datasets by "
                             f"episode_index; {where} holds {kind} episode {h.path} "
                             "(name the episodes to assess instead)")
        if h.index is not None:
            datasets.setdefault(Path(h.path), []).append(h.index)
    for root, indices in datasets.items():
        gone = selection.missing(indices)
        if gone:
            n = len(set(indices))
            raise UsageError(
                f"{OPTION} {selection.text}: dataset {root} has no episode "
                f"{_describe(gone)} (its {n} episode{'s' if n != 1 else ''}: "
                f"{format_indices(indices)})")
    return [h for h in handles if h.index is None or h.index in selection]
