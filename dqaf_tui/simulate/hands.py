"""Hand joint positions from a closure signal (0 open .. 1 closed), per hand type.

The inverse of the closure conventions of ``robots.py``: for a closure ``c`` the joint
values are chosen so that the profile's ``HandModel.closure`` gives back exactly ``c``
(as long as no joint reaches its end).

- Inspire (6 joints in [0, 1], 1 = open): the thumb rotation is pre-shaped and holds
  ``q_rot = 1 - R`` (``R = 0.6``: the thumb turned toward the palm); the five bending
  joints close by ``f_j = g_j (6 c - R) / 5`` with per-finger gains ``g_j`` of mean 1
  (the little finger curls more than the thumb), ``q_j = 1 - f_j``. Hence
  ``1 - mean(q) = c``, and the open hand reads ``c = R / 6 = 0.1`` at the least.
- BrainCo (6 joints in [0, 1], 0 = open): the same with ``q = f`` (thumb-aux pre-shaped).
- Dex1 gripper: ``q = 5.4 (1 - c)`` motor rad.
- Dex3-1: every closing joint at ``open + c (closed - open)``; the thumb rotation
  (thumb_0) at 0 and thumb_1 at 0.2 rad toward its bending side.
"""

from __future__ import annotations

import numpy as np

from dqaf_tui.robots import HandModel, HandType

INSPIRE_ROTATION = 0.6
_GAINS = np.array([1.10, 1.05, 1.00, 0.95, 0.90])  # mean 1


def min_closure(hand: HandType) -> float:
    """The smallest closure the hand's pre-shape allows (Inspire/BrainCo 0.1, else 0)."""
    return INSPIRE_ROTATION / 6.0 if hand in (HandType.INSPIRE, HandType.BRAINCO) else 0.0


def hand_qpos(hand: HandType, model: HandModel | None, closure: np.ndarray) -> np.ndarray:
    """(N, n_joints) joint values of one hand for closures (N,); (N, 0) without a hand."""
    c = np.clip(np.asarray(closure, dtype=np.float64), 0.0, 1.0)
    n = len(c)
    if hand in (HandType.INSPIRE, HandType.BRAINCO):
        bend = np.clip((6.0 * c[:, None] - INSPIRE_ROTATION) / 5.0 * _GAINS, 0.0, 1.0)
        if hand is HandType.INSPIRE:  # pinky, ring, middle, index, thumb-bend, thumb-rot
            q = np.hstack([1.0 - bend, np.full((n, 1), 1.0 - INSPIRE_ROTATION)])
        else:  # thumb, thumb-aux, index, middle, ring, pinky
            q = np.hstack([bend[:, 4:5], np.full((n, 1), INSPIRE_ROTATION), bend[:, 3::-1]])
        return q
    if hand is HandType.DEX1:
        return (5.4 * (1.0 - c))[:, None]
    if hand is HandType.DEX3 and model is not None:
        open_ = np.asarray(model.open_pos)
        closed = np.asarray(model.closed_pos)
        q = open_ + c[:, None] * (closed - open_)
        thumb1_sign = np.sign(closed[2]) if closed[2] != 0 else 1.0
        q[:, 0] = 0.0
        q[:, 1] = 0.2 * thumb1_sign
        return q
    return np.zeros((n, 0))
