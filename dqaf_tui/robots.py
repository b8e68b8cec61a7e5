"""Robot profiles: joint names, position limits and hand conventions.

A profile fixes the column layout of an Episode's ``state`` and ``command`` arrays:
the concatenation ``left_arm, right_arm, left_hand, right_hand`` (the order of the
LeRobot conversion of G1 recordings), and the position limits of every column.

Limits come from the URDF that xr_teleoperate's IK loads (``g1_body29_hand14.urdf``)
and the hand drivers' conventions; they are never derived from an episode.

Each hand type also defines a *closure* signal in [0, 1] (0 = open, 1 = closed):

- Inspire (DFX/FTP): 6 joints in [0, 1], 1 = open: ``closure = 1 - mean(q)``.
- BrainCo: 6 joints in [0, 1], 0 = open: ``closure = mean(q)``.
- Dex1 gripper: 1 joint in [0, 5.4] motor rad, 5.4 = open: ``closure = 1 - q / 5.4``.
- Dex3-1: 7 joints; the thumb rotation (thumb_0) and thumb_1 do not close the hand,
  so ``closure = mean_j (q_j - open_j) / (closed_j - open_j)`` over thumb_2 and the
  index/middle joints, whose open position is 0 and closed position is the limit on
  the side the joint bends toward (the sign differs between left and right hands).

Closure values are clipped to [0, 1].
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class BodyPart(StrEnum):
    """The four channel groups of a G1 episode (a single-arm robot uses the right ones)."""

    LEFT_ARM = "left_arm"
    RIGHT_ARM = "right_arm"
    LEFT_HAND = "left_hand"
    RIGHT_HAND = "right_hand"


ARMS = (BodyPart.LEFT_ARM, BodyPart.RIGHT_ARM)
HANDS = (BodyPart.LEFT_HAND, BodyPart.RIGHT_HAND)
PART_ORDER = (BodyPart.LEFT_ARM, BodyPart.RIGHT_ARM, BodyPart.LEFT_HAND, BodyPart.RIGHT_HAND)


class HandType(StrEnum):
    DEX3 = "dex3"
    DEX1 = "dex1"
    INSPIRE = "inspire"
    BRAINCO = "brainco"
    NONE = "none"
    GENERIC = "generic"


def spoken_joint(name: str) -> str:
    """A joint's name as words: ``kRightWristPitch`` -> ``right wrist pitch``,
    ``left_elbow_joint`` -> ``left elbow joint``."""
    base = name[1:] if len(name) > 1 and name[0] == "k" and name[1].isupper() else name
    words = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", " ", base).replace("_", " ").split()
    return " ".join(w.lower() for w in words) or name


@dataclass(frozen=True)
class Joint:
    """One commanded degree of freedom; ``lower``/``upper`` are NaN when unknown."""

    name: str
    lower: float
    upper: float
    velocity_limit: float = float("nan")

    @property
    def has_limits(self) -> bool:
        return bool(np.isfinite(self.lower) and np.isfinite(self.upper) and self.upper > self.lower)


@dataclass(frozen=True)
class HandModel:
    """Closure convention of one hand: per-joint open and closed positions.

    ``closure(q) = clip(mean over the closing joints of (q - open) / (closed - open), 0, 1)``.
    Joints with ``closing = False`` (thumb rotation) are not averaged.
    """

    kind: HandType
    open_pos: tuple[float, ...]
    closed_pos: tuple[float, ...]
    closing: tuple[bool, ...]

    def closure(self, q: np.ndarray) -> np.ndarray:
        """Normalized closure (N,) from hand joint positions (N, n_joints); NaN rows stay NaN."""
        q = np.asarray(q, dtype=np.float64)
        if q.ndim != 2 or q.shape[1] != len(self.open_pos) or q.shape[1] == 0:
            raise ValueError(f"{self.kind} hand expects {len(self.open_pos)} joints, got {q.shape}")
        mask = np.asarray(self.closing, dtype=bool)
        open_ = np.asarray(self.open_pos, dtype=np.float64)[mask]
        closed = np.asarray(self.closed_pos, dtype=np.float64)[mask]
        frac = (q[:, mask] - open_) / (closed - open_)
        return np.clip(frac.mean(axis=1), 0.0, 1.0)


@dataclass(frozen=True)
class RobotProfile:
    """Column layout, limits and hand model of one robot configuration."""

    name: str
    hand: HandType
    parts: dict[BodyPart, tuple[Joint, ...]]
    hand_models: dict[BodyPart, HandModel] = field(default_factory=dict)
    description: str = ""

    def __hash__(self) -> int:
        # the generated hash would hash the dict fields and fail; equal profiles share
        # name and joints, so these make a valid hash
        return hash((self.name, self.joints))

    @property
    def joints(self) -> tuple[Joint, ...]:
        return tuple(j for p in PART_ORDER for j in self.parts.get(p, ()))

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def dim(self) -> int:
        return len(self.joints)

    def slices(self) -> dict[BodyPart, slice]:
        """Column slice of each body part present in the profile."""
        out: dict[BodyPart, slice] = {}
        start = 0
        for p in PART_ORDER:
            n = len(self.parts.get(p, ()))
            if n:
                out[p] = slice(start, start + n)
            start += n
        return out

    def columns(self, parts: tuple[BodyPart, ...]) -> np.ndarray:
        """Integer column indices of the given body parts, in layout order."""
        sl = self.slices()
        idx = [np.arange(sl[p].start, sl[p].stop) for p in PART_ORDER if p in parts and p in sl]
        return np.concatenate(idx) if idx else np.zeros(0, dtype=np.intp)

    def limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper position limits (D,), NaN where unknown."""
        js = self.joints
        return (
            np.array([j.lower for j in js], dtype=np.float64),
            np.array([j.upper for j in js], dtype=np.float64),
        )

    def part_sizes(self) -> dict[BodyPart, int]:
        return {p: len(self.parts.get(p, ())) for p in PART_ORDER}


# --- G1 arms ------------------------------------------------------------------------

_ARM_JOINTS = ("ShoulderPitch", "ShoulderRoll", "ShoulderYaw", "Elbow", "WristRoll",
               "WristPitch", "WristYaw")
_ARM_LIMITS = {
    "left": [(-3.0892, 2.6704), (-1.5882, 2.2515), (-2.618, 2.618), (-1.0472, 2.0944),
             (-1.972222, 1.972222), (-1.614430, 1.614430), (-1.614430, 1.614430)],
    "right": [(-3.0892, 2.6704), (-2.2515, 1.5882), (-2.618, 2.618), (-1.0472, 2.0944),
              (-1.972222, 1.972222), (-1.614430, 1.614430), (-1.614430, 1.614430)],
}
_ARM_VEL = (37.0, 37.0, 37.0, 37.0, 37.0, 22.0, 22.0)


def _arm(side: str) -> tuple[Joint, ...]:
    prefix = "kLeft" if side == "left" else "kRight"
    return tuple(
        Joint(f"{prefix}{n}", lo, hi, v)
        for n, (lo, hi), v in zip(_ARM_JOINTS, _ARM_LIMITS[side], _ARM_VEL, strict=True)
    )


# --- hands ----------------------------------------------------------------------------

def _inspire(side: str) -> tuple[tuple[Joint, ...], HandModel]:
    prefix = "kLeftHand" if side == "left" else "kRightHand"
    names = ("Pinky", "Ring", "Middle", "Index", "ThumbBend", "ThumbRotation")
    joints = tuple(Joint(prefix + n, 0.0, 1.0) for n in names)
    return joints, HandModel(HandType.INSPIRE, (1.0,) * 6, (0.0,) * 6, (True,) * 6)


def _brainco(side: str) -> tuple[tuple[Joint, ...], HandModel]:
    prefix = "kLeftHand" if side == "left" else "kRightHand"
    names = ("Thumb", "ThumbAux", "Index", "Middle", "Ring", "Pinky")
    joints = tuple(Joint(prefix + n, 0.0, 1.0) for n in names)
    return joints, HandModel(HandType.BRAINCO, (0.0,) * 6, (1.0,) * 6, (True,) * 6)


def _dex1(side: str) -> tuple[tuple[Joint, ...], HandModel]:
    prefix = "kLeftGripper" if side == "left" else "kRightGripper"
    return (Joint(prefix, 0.0, 5.4),), HandModel(HandType.DEX1, (5.4,), (0.0,), (True,))


def _dex3(side: str) -> tuple[tuple[Joint, ...], HandModel]:
    """Dex3-1: joint order as recorded (left: thumb 0-2, middle 0-1, index 0-1; right:
    thumb 0-2, index 0-1, middle 0-1). Limits from the Dex3-1 URDF."""
    s = 1.0 if side == "right" else -1.0  # finger joints bend positive on the right
    fingers = ("Middle", "Index") if side == "left" else ("Index", "Middle")
    prefix = "kLeftHand" if side == "left" else "kRightHand"
    thumb1 = (-0.724312, 1.047198) if side == "left" else (-1.047198, 0.724312)
    thumb2 = (0.0, 1.7453) if side == "left" else (-1.7453, 0.0)
    joints = [Joint(prefix + "Thumb0", -1.0472, 1.0472), Joint(prefix + "Thumb1", *thumb1),
              Joint(prefix + "Thumb2", *thumb2)]
    for f in fingers:
        lim0 = sorted((0.0, s * 1.5708))
        lim1 = sorted((0.0, s * 1.7453))
        joints += [Joint(f"{prefix}{f}0", *lim0), Joint(f"{prefix}{f}1", *lim1)]
    # The thumb tip closes toward the thumb2 limit away from 0; fingers toward s * limit.
    thumb2_closed = thumb2[1] if side == "left" else thumb2[0]
    closed = (0.0, 0.0, thumb2_closed, s * 1.5708, s * 1.7453, s * 1.5708, s * 1.7453)
    model = HandModel(HandType.DEX3, (0.0,) * 7, closed,
                      (False, False, True, True, True, True, True))
    return tuple(joints), model


_HAND_BUILDERS = {
    HandType.INSPIRE: _inspire,
    HandType.BRAINCO: _brainco,
    HandType.DEX1: _dex1,
    HandType.DEX3: _dex3,
}

#: End-effector vector length recorded per hand type (Inspire and BrainCo share 6).
EE_LENGTH = {HandType.DEX3: 7, HandType.INSPIRE: 6, HandType.BRAINCO: 6, HandType.DEX1: 1,
             HandType.NONE: 0}


def _g1_name(hand: HandType) -> str:
    return f"g1_{'nohand' if hand is HandType.NONE else hand.value}"


def g1_profile(hand: HandType) -> RobotProfile:
    """The G1 29-DoF profile with the given hand type on both sides."""
    parts: dict[BodyPart, tuple[Joint, ...]] = {
        BodyPart.LEFT_ARM: _arm("left"), BodyPart.RIGHT_ARM: _arm("right")}
    models: dict[BodyPart, HandModel] = {}
    if hand in _HAND_BUILDERS:
        for side, part in (("left", BodyPart.LEFT_HAND), ("right", BodyPart.RIGHT_HAND)):
            joints, model = _HAND_BUILDERS[hand](side)
            parts[part] = joints
            models[part] = model
    return RobotProfile(name=_g1_name(hand),
                        hand=hand, parts=parts, hand_models=models,
                        description="Unitree G1 without hands" if hand is HandType.NONE
                        else f"Unitree G1 with {hand.value} hands")


PROFILES: dict[str, RobotProfile] = {
    p.name: p for p in (g1_profile(h) for h in (HandType.DEX3, HandType.DEX1, HandType.INSPIRE,
                                                HandType.BRAINCO, HandType.NONE))
}


def get_profile(name: str) -> RobotProfile:
    """Profile by name (``g1_dex3``, ``g1_dex1``, ``g1_inspire``, ``g1_brainco``, ``g1_nohand``)."""
    try:
        return PROFILES[name]
    except KeyError:
        known = ", ".join(sorted(PROFILES))
        raise KeyError(f"unknown robot profile {name!r} (known: {known})") from None


def profile_for_ee_length(n: int, hint: str | None = None) -> RobotProfile:
    """Choose the G1 profile from the recorded end-effector length.

    Inspire and BrainCo both record 6 values: ``hint`` (a profile name from the task
    file) decides; without one, Inspire (the more common) is assumed by the caller,
    who should warn.
    """
    if hint is not None:
        prof = get_profile(hint)
        expected = EE_LENGTH.get(prof.hand, 0)
        if expected != n:
            raise ValueError(f"robot {hint!r} expects {expected} hand values per side, "
                             f"the recording has {n}")
        return prof
    by_len = {7: HandType.DEX3, 6: HandType.INSPIRE, 1: HandType.DEX1, 0: HandType.NONE}
    if n not in by_len:
        raise ValueError(f"no G1 hand records {n} values per side (known: 7, 6, 1, 0)")
    return PROFILES[_g1_name(by_len[n])]


def generic_profile(name: str, joint_names: list[str],
                    lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                    ) -> RobotProfile:
    """A profile for a robot without a built-in profile (e.g. a 6-DoF SO-101 arm).

    Joints whose names contain ``gripper`` or ``hand`` form the right hand (closure =
    position normalized over the limits when known); all others form the right arm.
    Limits are unknown (NaN) unless given.
    """
    n = len(joint_names)
    lo = np.full(n, np.nan) if lower is None else np.asarray(lower, dtype=np.float64)
    hi = np.full(n, np.nan) if upper is None else np.asarray(upper, dtype=np.float64)
    arm: list[Joint] = []
    hand: list[Joint] = []
    for i, jn in enumerate(joint_names):
        j = Joint(jn, float(lo[i]), float(hi[i]))
        (hand if ("gripper" in jn.lower() or "hand" in jn.lower()) else arm).append(j)
    parts = {BodyPart.RIGHT_ARM: tuple(arm)}
    models: dict[BodyPart, HandModel] = {}
    if hand:
        parts[BodyPart.RIGHT_HAND] = tuple(hand)
        if all(j.has_limits for j in hand):
            models[BodyPart.RIGHT_HAND] = HandModel(
                HandType.GENERIC, tuple(j.lower for j in hand), tuple(j.upper for j in hand),
                (True,) * len(hand))
    return RobotProfile(name=name, hand=HandType.GENERIC, parts=parts, hand_models=models,
                        description="generic profile built from the dataset's names")
