"""Deriving an episode's current decision from its append-only log.

The log of one episode, in order, is folded onto a stack: ``accept`` and ``redo`` push,
``undo`` pops (it cancels the latest decision not yet undone). The top of the stack is
the current decision; an empty stack means undecided. So ``accept, undo`` leaves no
decision, and ``accept, redo, undo`` leaves the ``accept``.
"""

from __future__ import annotations

from collections.abc import Iterable

from dqaf_tui.store.rows import DecisionAction, DecisionRow


def fold(log: Iterable[DecisionRow]) -> list[DecisionRow]:
    """The decisions of ONE episode still in force, oldest first, from its log in
    id order. An ``undo`` with nothing left to cancel is ignored (the store never
    writes one)."""
    stack: list[DecisionRow] = []
    for entry in log:
        if entry.action is DecisionAction.UNDO:
            if stack:
                stack.pop()
        else:
            stack.append(entry)
    return stack


def current(log: Iterable[DecisionRow]) -> DecisionRow | None:
    """The decision in force for ONE episode's log, or None if undecided."""
    stack = fold(log)
    return stack[-1] if stack else None


def current_by_episode(log: Iterable[DecisionRow]) -> dict[str, DecisionRow]:
    """The decision in force per episode key, for a log mixing episodes (id order).
    Undecided episodes are absent."""
    stacks: dict[str, list[DecisionRow]] = {}
    for entry in log:
        stacks.setdefault(entry.episode_key, []).append(entry)
    result: dict[str, DecisionRow] = {}
    for key, entries in stacks.items():
        top = current(entries)
        if top is not None:
            result[key] = top
    return result
