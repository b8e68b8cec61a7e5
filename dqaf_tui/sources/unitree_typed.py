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
from itertools import chain
from operator import attrgetter
from typing import Any

import msgspec
import numpy as np

from dqaf_tui.robots import PART_ORDER, RobotProfile, profile_for_ee_length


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
#: The ``qpos`` of each part, in ``PART_ORDER`` (left arm, right arm, left hand, right hand).
_PARTS = attrgetter("left_arm.qpos", "right_arm.qpos", "left_ee.qpos", "right_ee.qpos")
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


def _kind_rows(groups: list[_Group]) -> tuple[tuple[int, ...], np.ndarray] | None:
    """(length of each part's vectors, values (m, sum of them)) of one kind (states or
    actions) over the frames, in ``PART_ORDER``; None unless every frame has every
    part, each part's vectors all of one length."""
    try:
        vectors = list(map(_PARTS, groups))
    except AttributeError:  # a null part
        return None
    lengths = {tuple(map(len, v)) for v in vectors}
    if len(lengths) != 1:
        return None
    widths = lengths.pop()
    flat = np.fromiter(chain.from_iterable(chain.from_iterable(vectors)), np.float64,
                       count=len(vectors) * sum(widths))
    return widths, flat.reshape(len(vectors), sum(widths))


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
    states, actions = [_kind_rows(list(map(attrgetter(kind), frames))) for kind in _KINDS]
    if states is None or actions is None or states[0] != actions[0]:
        return None
    (widths, state), (_, command) = states, actions
    n_hand = widths[2]
    if widths[3] != n_hand:
        return None
    try:
        robot = profile_for_ee_length(n_hand, robot_hint)
    except (ValueError, KeyError):
        return None
    sizes = robot.part_sizes()
    if widths != tuple(sizes[p] for p in PART_ORDER):
        return None
    if not (np.isfinite(state).all() and np.isfinite(command).all()):
        return None
    colors = [f.colors or {} for f in frames]
    return TypedColumns({"info": doc.info, "text": doc.text}, robot, n_hand, idx, colors,
                        state, command)
