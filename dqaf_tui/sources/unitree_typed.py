"""Typed one-pass decoding of a well-formed xr_teleoperate ``data.json``.

Nearly every recording is a complete file in the recorder's own layout: every frame
an object with an integer ``idx``, ``states`` and ``actions`` each holding the four
parts (``left_arm``, ``right_arm``, ``left_ee``, ``right_ee``) with a ``qpos`` list of
JSON numbers, and string image paths in ``colors``. :func:`decode_typed` decodes such
a file against that schema with ``msgspec``: the fields the assessment does not use
(``qvel``, ``torque``, ``body``, ``depths``, ``tactiles``, ...) are skipped without
building Python objects, and the types are checked while parsing, so the columns
become arrays without a per-value check. On a 15 s, 30 Hz recording this is about
twice as fast as a generic parse followed by the checked conversion.

The contract is all or nothing: :func:`decode_typed` returns the columns only when
the file is exactly this common case (the schema holds; ``idx`` strictly increasing;
each part's vectors all of one length, the one the robot profile expects; every value
finite) and ``None`` otherwise, in which case the general reader (``unitree_json``)
reads the file and reports what is unusual about it. Both give the same episode for
every file this one accepts.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter
from typing import Any

import msgspec
import numpy as np

from dqaf_tui.robots import HANDS, PART_ORDER, BodyPart, RobotProfile, profile_for_ee_length


class _Part(msgspec.Struct, gc=False):
    qpos: list[float]


class _Group(msgspec.Struct, gc=False):
    left_arm: _Part | None = None
    right_arm: _Part | None = None
    left_ee: _Part | None = None
    right_ee: _Part | None = None


class _Frame(msgspec.Struct, gc=False):
    idx: int
    states: _Group
    actions: _Group
    colors: dict[str, str] | None = None


class _Document(msgspec.Struct):
    data: list[_Frame]
    info: Any = None
    text: Any = None


_DECODER = msgspec.json.Decoder(_Document)
_ATTRS = {BodyPart.LEFT_ARM: "left_arm", BodyPart.RIGHT_ARM: "right_arm",
          BodyPart.LEFT_HAND: "left_ee", BodyPart.RIGHT_HAND: "right_ee"}
_KINDS = ("states", "actions")


@dataclass(frozen=True)
class TypedColumns:
    """The columns of a well-formed recording (module docstring)."""

    header: dict[str, Any]
    robot: RobotProfile
    hand_values: int
    idx: list[int]
    colors: list[dict[str, str]]
    state: np.ndarray
    command: np.ndarray


def _column(groups: list[_Group], attr: str) -> np.ndarray | None:
    """(m, k) values of one part over the frames, or None unless every frame has the
    part with a vector of one common length."""
    parts = list(map(attrgetter(attr), groups))
    if any(p is None for p in parts):
        return None
    try:
        values = np.asarray([p.qpos for p in parts], dtype=np.float64)
    except ValueError:  # vectors of different lengths
        return None
    return values if values.ndim == 2 else None


def decode_typed(raw: bytes, robot_hint: str | None = None) -> TypedColumns | None:
    """The columns of ``raw`` when it is a well-formed recording, else ``None``."""
    try:
        doc = _DECODER.decode(raw)
    except msgspec.DecodeError:  # also a schema mismatch (ValidationError)
        return None
    frames = doc.data
    if not frames:
        return None
    idx = [f.idx for f in frames]
    try:
        if (np.diff(np.asarray(idx, dtype=np.int64)) <= 0).any():
            return None
    except OverflowError:
        return None
    columns: dict[tuple[str, BodyPart], np.ndarray] = {}
    for kind in _KINDS:
        groups = list(map(attrgetter(kind), frames))
        for part in PART_ORDER:
            col = _column(groups, _ATTRS[part])
            if col is None:
                return None
            columns[kind, part] = col
    widths = {columns[kind, hand].shape[1] for kind in _KINDS for hand in HANDS}
    if len(widths) != 1:
        return None
    n_hand = widths.pop()
    try:
        robot = profile_for_ee_length(n_hand, robot_hint)
    except (ValueError, KeyError):
        return None
    sizes = robot.part_sizes()
    if any(columns[kind, p].shape[1] != sizes[p] for kind in _KINDS for p in PART_ORDER):
        return None
    state, command = (np.concatenate([columns[kind, p] for p in PART_ORDER], axis=1)
                      for kind in _KINDS)
    if not (np.isfinite(state).all() and np.isfinite(command).all()):
        return None
    colors = [f.colors or {} for f in frames]
    return TypedColumns({"info": doc.info, "text": doc.text}, robot, n_hand, idx, colors,
                        state, command)
