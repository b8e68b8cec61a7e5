"""A kinematic sketch of the G1 arms: where the hands are, for the rendered camera view.

Not the URDF: a two-link arm per side, enough to draw the scene consistently with the
joint trajectories. Body frame: x forward, y left, z up, origin between the shoulders.

    elbow = shoulder + Ry(pitch) Rx(roll) Rz(yaw) [0, 0, -L1]
    hand  = elbow + Ry(pitch) Rx(roll) Rz(yaw) Ry(-(elbow + E0)) [0, 0, -L2]

with the shoulders at ``y = +-0.15 m``, ``L1 = 0.20 m`` (upper arm), ``L2 = 0.28 m``
(forearm to palm centre) and an elbow offset ``E0 = 0.3 rad``. The wrist joints only
turn the drawn hand (``wrist_yaw``) and do not move its centre.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

SHOULDER_Y = 0.15
UPPER_ARM = 0.20
FOREARM = 0.28
ELBOW_OFFSET = 0.3


def _rot(axis: str, a: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices about ``axis`` by angles ``a`` (N,)."""
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    if axis == "x":
        m = [[o, z, z], [z, c, -s], [z, s, c]]
    elif axis == "y":
        m = [[c, z, s], [z, o, z], [-s, z, c]]
    else:
        m = [[c, -s, z], [s, c, z], [z, z, o]]
    return np.moveaxis(np.array(m), (0, 1), (1, 2))


@dataclass(frozen=True)
class ArmPoints:
    """Positions (N, 3) along one arm, and the forearm's unit direction (N, 3)."""

    shoulder: np.ndarray
    elbow: np.ndarray
    hand: np.ndarray
    forearm_dir: np.ndarray
    wrist_yaw: np.ndarray


def arm_points(q: np.ndarray, side: str) -> ArmPoints:
    """Sketch forward kinematics of one arm for joint rows ``q`` (N, 7); side left|right."""
    q = np.asarray(q, dtype=np.float64)
    n = len(q)
    sign = 1.0 if side == "left" else -1.0
    shoulder = np.tile([0.0, sign * SHOULDER_Y, 0.0], (n, 1))
    r = _rot("y", q[:, 0]) @ _rot("x", q[:, 1]) @ _rot("z", q[:, 2])
    elbow = shoulder + r @ np.array([0.0, 0.0, -UPPER_ARM])
    fore = (r @ _rot("y", -(q[:, 3] + ELBOW_OFFSET))) @ np.array([0.0, 0.0, -1.0])
    return ArmPoints(shoulder, elbow, elbow + FOREARM * fore, fore, q[:, 6].copy())
