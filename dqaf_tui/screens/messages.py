"""Messages between the engine bridge, the app and its screens (small dataclasses)."""

from __future__ import annotations

from dataclasses import dataclass, field

from textual.message import Message

from dqaf_tui.events import Event


@dataclass
class EngineEvent(Message):
    """One engine event other than live progress, delivered on the UI thread."""

    event: Event


@dataclass
class EngineScanned(Message):
    """The engine's start-up scan is done: every episode it found was announced
    (this message comes after their :class:`EngineEvent` messages)."""


@dataclass
class LiveTick(Message):
    """Live progress is waiting in the bridge (taken with ``EngineBridge.take_live``).

    At most one is pending at a time, however fast the engine reports."""


@dataclass
class RowsChanged(Message):
    """Rows of these episodes changed in the app's queue model (sent to every screen)."""

    keys: frozenset[str] = field(default_factory=frozenset)


@dataclass
class LiveChanged(Message):
    """Live progress or alerts of these episodes changed (sent to every screen)."""

    keys: frozenset[str] = field(default_factory=frozenset)
