"""The words and colour of a take's outcome (its verdict, or why it has none), shared
by every view that shows one.

The stored verdict is ``pass`` or ``fail``; what the operator reads says more, so
that it cannot mislead:

- a take that cannot be judged (``verdict_basis`` ``unmeasurable``: too short, or no
  metric could be computed) reads "cannot be judged: redo", not a score and a FAIL;
- a passing take with major items (the pass limit is ``[analysis].max_major_for_pass``)
  reads "pass, N things to fix", not a plain PASS;
- otherwise PASS or FAIL.

A take that could not be assessed at all shows its failure reason
(:func:`failure_text`): the beginning of it, which says what is wrong.

One rule for every place a person reads an outcome, so it lives in the core: the
station's widgets, the command line's summary table (``commands/summary.py``) and the
queue's filter (``watch.queue_model``: "to fix" finds what the verdict column shows)
word verdicts the same way. Importing this module imports nothing of Textual.
"""

from __future__ import annotations

from dataclasses import dataclass

UNMEASURABLE = "unmeasurable"


@dataclass(frozen=True)
class VerdictLabel:
    """How one verdict reads: ``long`` for a header, ``short`` for a table cell, in
    ``badge`` (reversed colours) or ``style`` (coloured text)."""

    long: str
    short: str
    badge: str
    style: str
    judged: bool = True
    """False when the take cannot be judged: its score and counts mean nothing."""


def _things(n: int) -> str:
    return f"{n} thing{'s' if n != 1 else ''}"


def verdict_label(verdict: str | None, major: int | None,
                  basis: str | None = None) -> VerdictLabel | None:
    """The label of ``verdict`` with ``major`` major items on ``basis`` (the report's
    ``verdict_basis``); None when there is no verdict yet."""
    if basis == UNMEASURABLE:
        return VerdictLabel("CANNOT BE JUDGED: REDO", "cannot judge: redo",
                            "bold white on red", "bold red", judged=False)
    if verdict == "pass" and major:
        return VerdictLabel(f"PASS, {_things(major)} to fix", f"pass, {major} to fix",
                            "bold black on yellow", "yellow")
    if verdict == "pass":
        return VerdictLabel("PASS", "pass", "bold black on green", "green")
    if verdict == "fail":
        return VerdictLabel("FAIL", "fail", "bold white on red", "bold red")
    return None


def failure_text(reason: str | None, path: str = "") -> str:
    """Why a take could not be assessed, for a cell or a header: ``reason`` without the
    episode folder ``path`` it usually starts with (the row already names the episode),
    so that its beginning says what is wrong (``data.json: is a directory, not a
    file``; ``holds no complete frame``)."""
    text = (reason or "analysis failed").strip()
    rest = text[len(path):] if path and text.startswith(path) else ""
    if rest[:1] in ("/", "\\", ":"):  # the folder itself, not a sibling ``episode_10``
        text = rest.lstrip("/\\").removeprefix(":").strip() or text
    return text


def clip(text: str, n: int) -> str:
    """``text`` cut to ``n`` characters keeping its beginning, ``…`` at the end."""
    return text if len(text) <= n else text[:max(n - 1, 0)] + "…"
