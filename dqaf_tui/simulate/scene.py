"""The table-top world of the pick task: where the hands and the can are, frame by frame.

The hands come from the measured arm positions through the kinematic sketch. The can
(radius 3.3 cm, height 12 cm) starts just in front of the right palm of the episode's
planned grasp pose (4.5 cm along the forearm, horizontally); the table top lies half
a can below that point. Grasping is decided per frame from the measured right-hand
closure ``c``:

- the can is taken when ``c >= 0.35`` and the palm is within 8 cm of the can's centre;
  it then moves with the palm, keeping the offset it had when taken;
- while held, the fingers stop on the can: the measured closure is capped at the
  contact closure (the command may ask for more);
- it is let go when ``c < 0.28`` and then stands on the table below where it was.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dqaf_tui.simulate.kinematics import ArmPoints, arm_points

CAN_RADIUS = 0.033
CAN_HALF_HEIGHT = 0.06
ATTACH_CLOSURE = 0.35
RELEASE_CLOSURE = 0.28
REACH = 0.08
PALM_TO_CAN = 0.045


@dataclass(frozen=True)
class Scene:
    """Per-frame geometry for rendering; positions in metres, body frame."""

    left: ArmPoints
    right: ArmPoints
    closure_left: np.ndarray
    closure_right: np.ndarray
    can: np.ndarray          # (N, 3) centre of the can
    grasped: np.ndarray      # (N,) bool
    can_home: np.ndarray     # (3,) where the can stood at the start
    table_z: float

    @property
    def n(self) -> int:
        return len(self.can)


def can_home_for(grasp_arm: np.ndarray) -> np.ndarray:
    """The can's centre at the start: in front of the palm of the planned grasp pose."""
    pts = arm_points(np.asarray(grasp_arm, dtype=np.float64)[None, :], "right")
    ahead = pts.forearm_dir[0] * np.array([1.0, 1.0, 0.0])
    ahead /= max(float(np.linalg.norm(ahead)), 1e-9)
    return pts.hand[0] + PALM_TO_CAN * ahead


def track_can(hand: np.ndarray, closure: np.ndarray, home: np.ndarray, contact: float,
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Can centre (N, 3), held flag (N,) and contact-capped closure (N,) (module rules)."""
    n = len(hand)
    can = np.empty((n, 3))
    held = np.zeros(n, dtype=bool)
    capped = np.asarray(closure, dtype=np.float64).copy()
    table_centre_z = home[2]
    pos = home.astype(np.float64).copy()
    offset = np.zeros(3)
    holding = False
    for i in range(n):
        c = capped[i]
        if holding and c < RELEASE_CLOSURE:
            holding = False
            pos = np.array([pos[0], pos[1], table_centre_z])
        elif not holding and c >= ATTACH_CLOSURE and np.linalg.norm(hand[i] - pos) < REACH:
            holding = True
            offset = pos - hand[i]
        if holding:
            capped[i] = min(c, contact)
            pos = hand[i] + offset
            pos[2] = max(pos[2], table_centre_z)
        can[i] = pos
        held[i] = holding
    return can, held, capped


def build_scene(left_arm: np.ndarray, right_arm: np.ndarray, closure_left: np.ndarray,
                closure_right: np.ndarray, grasp_arm: np.ndarray, contact: float,
                ) -> Scene:
    """The scene of one episode from measured arm rows (N, 7) and hand closures (N,).

    ``closure_right`` is the hand's closure before contact; the scene's
    ``closure_right`` is capped by the can while it is held.
    """
    home = can_home_for(grasp_arm)
    right = arm_points(right_arm, "right")
    can, held, capped = track_can(right.hand, closure_right, home, contact)
    return Scene(left=arm_points(left_arm, "left"), right=right,
                 closure_left=np.asarray(closure_left, dtype=np.float64),
                 closure_right=capped, can=can, grasped=held, can_home=home,
                 table_z=float(home[2] - CAN_HALF_HEIGHT))
