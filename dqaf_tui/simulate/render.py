"""Rendered camera views of the pick scene (OpenCV drawing, 640x480 BGR).

- Head camera (``color_0``): a pinhole camera above the table looking straight down,
  at ``C = (0.30, 0, 0.55)`` m in the body frame with focal length 620 px:
  ``u = 320 - f (y - C_y) / (C_z - z)``, ``v = 240 - f (x - C_x) / (C_z - z)``
  (forward is up in the image, the robot's right is on the right). It shows the table,
  the can's spot, the can as a cylinder with its shadow (lifted: shadow apart, can
  larger), both forearms and hands, whose fingers curl with the measured closure.
- Wrist cameras (``color_1`` left, ``color_2`` right; monocular head layout): at the
  wrist, 10 cm behind the palm, looking along the forearm (focal length 420 px): the
  can as a box whose size grows as the hand approaches it, the fingertips at the
  image edges moving in as the hand closes.

Flat colours and few edges keep the JPEGs small; the static background is drawn once.
"""

from __future__ import annotations

import numpy as np

from dqaf_tui.simulate.kinematics import ArmPoints
from dqaf_tui.simulate.scene import CAN_HALF_HEIGHT, CAN_RADIUS, Scene

WIDTH, HEIGHT = 640, 480
CAM = np.array([0.30, 0.0, 0.55])
FOCAL = 620.0
WRIST_FOCAL = 420.0
WRIST_BACK = 0.10
HEAD, LEFT_WRIST, RIGHT_WRIST = "color_0", "color_1", "color_2"
CAMERAS = (HEAD, LEFT_WRIST, RIGHT_WRIST)

_FLOOR = (52, 52, 58)
_TABLE = (96, 142, 186)
_TABLE_EDGE = (62, 98, 132)
_SHADOW = (70, 108, 146)
_SPOT = (78, 120, 160)
_CAN = (40, 40, 185)
_CAN_SIDE = (30, 30, 140)
_CAN_TOP = (150, 150, 215)
_ARM = (150, 150, 158)
_HAND = (205, 205, 212)
_FINGER = (180, 180, 190)
_TORSO = (80, 80, 88)
_WALL = (120, 118, 112)


def project(p: np.ndarray) -> tuple[float, float, float]:
    """Image point (u, v) and pixels per metre at that depth for a body-frame point."""
    depth = max(CAM[2] - p[2], 0.05)
    s = FOCAL / depth
    return WIDTH / 2 - s * (p[1] - CAM[1]), HEIGHT / 2 - s * (p[0] - CAM[0]), s


def _pt(u: float, v: float) -> tuple[int, int]:
    return round(u), round(v)


class Renderer:
    """Draws the frames of one episode's scene; ``frame(i)`` -> {camera: image}."""

    def __init__(self, scene: Scene, cameras: tuple[str, ...] = (HEAD,)) -> None:
        unknown = [c for c in cameras if c not in CAMERAS]
        if unknown:
            raise ValueError(f"unknown camera(s) {unknown} (known: {', '.join(CAMERAS)})")
        self.scene = scene
        self.cameras = cameras
        self._background = self._draw_background() if HEAD in cameras else None

    def frame(self, i: int) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for cam in self.cameras:
            if cam == HEAD:
                out[cam] = self.head(i)
            else:
                out[cam] = self.wrist(i, "left" if cam == LEFT_WRIST else "right")
        return out

    # --- head camera -------------------------------------------------------------

    def _draw_background(self) -> np.ndarray:
        import cv2

        img = np.full((HEIGHT, WIDTH, 3), _FLOOR, np.uint8)
        z = self.scene.table_z
        corners = [np.array(c) for c in ((0.17, 0.6, z), (0.9, 0.6, z), (0.9, -0.6, z),
                                         (0.17, -0.6, z))]
        poly = np.array([_pt(*project(c)[:2]) for c in corners], np.int32)
        cv2.fillPoly(img, [poly], _TABLE, cv2.LINE_AA)
        cv2.polylines(img, [poly], True, _TABLE_EDGE, 3, cv2.LINE_AA)
        u, v, s = project(np.array([*self.scene.can_home[:2], z]))
        cv2.circle(img, _pt(u, v), round(s * CAN_RADIUS * 1.35), _SPOT, 2, cv2.LINE_AA)
        torso = np.array([_pt(*project(np.array(c))[:2]) for c in
                          ((0.08, 0.13, 0.0), (0.08, -0.13, 0.0), (-0.2, -0.13, 0.0),
                           (-0.2, 0.13, 0.0))], np.int32)
        cv2.fillPoly(img, [torso], _TORSO, cv2.LINE_AA)
        return img

    def head(self, i: int) -> np.ndarray:
        import cv2

        sc = self.scene
        assert self._background is not None
        img = self._background.copy()
        for arm in (sc.left, sc.right):  # shadows of the hands on the table
            hu, hv, hs = project(np.array([*arm.hand[i, :2], sc.table_z]))
            cv2.ellipse(img, _pt(hu + 6, hv + 4), (round(hs * 0.05), round(hs * 0.035)), 0,
                        0, 360, _SHADOW, -1, cv2.LINE_AA)
        hands = ((sc.left, sc.closure_left), (sc.right, sc.closure_right))
        geo = [self._hand_geometry(arm, i) for arm, _ in hands]
        for (arm, _), g in zip(hands, geo, strict=True):
            self._draw_palm(img, arm.elbow[i], g)
        self._draw_can(img, sc.can[i])
        for (_, closure), g in zip(hands, geo, strict=True):
            self._draw_fingers(img, g, float(closure[i]))
        return img

    def _draw_can(self, img: np.ndarray, c: np.ndarray) -> None:
        import cv2

        z = self.scene.table_z
        lift = c[2] - CAN_HALF_HEIGHT - z
        su, sv, ss = project(np.array([c[0], c[1], z]))
        cv2.circle(img, _pt(su + 40 * lift / 0.1 + 3, sv + 3), round(ss * CAN_RADIUS * 1.05),
                   _SHADOW, -1, cv2.LINE_AA)
        half = np.array([0.0, 0.0, CAN_HALF_HEIGHT])
        bu, bv, bs = project(c - half)
        tu, tv, ts = project(c + half)
        cv2.circle(img, _pt(bu, bv), round(bs * CAN_RADIUS), _CAN_SIDE, -1, cv2.LINE_AA)
        cv2.line(img, _pt(bu, bv), _pt(tu, tv), _CAN_SIDE, max(1, round(2 * bs * CAN_RADIUS)),
                 cv2.LINE_AA)
        cv2.circle(img, _pt(tu, tv), round(ts * CAN_RADIUS), _CAN, -1, cv2.LINE_AA)
        cv2.circle(img, _pt(tu, tv), round(ts * CAN_RADIUS * 0.75), _CAN_TOP, 2, cv2.LINE_AA)

    @staticmethod
    def _hand_geometry(arm: ArmPoints, i: int) -> tuple[np.ndarray, np.ndarray, float]:
        """Image centre of the palm, unit image direction of the fingers, px per metre."""
        hu, hv, hs = project(arm.hand[i])
        fwd = arm.forearm_dir[i]
        d = np.array([-fwd[1], -fwd[0]])  # image direction of the forearm
        norm = float(np.hypot(*d))
        d = d / norm if norm > 1e-6 else np.array([0.0, -1.0])
        yaw = 0.5 * float(arm.wrist_yaw[i])
        c, s = np.cos(yaw), np.sin(yaw)
        return np.array([hu, hv]), np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]]), hs

    @staticmethod
    def _draw_palm(img: np.ndarray, elbow: np.ndarray,
                   geo: tuple[np.ndarray, np.ndarray, float]) -> None:
        import cv2

        centre, d, hs = geo
        eu, ev, _ = project(elbow)
        cv2.line(img, _pt(eu, ev), _pt(*centre), _ARM, max(2, round(hs * 0.05)), cv2.LINE_AA)
        angle = float(np.degrees(np.arctan2(d[1], d[0])))
        cv2.ellipse(img, _pt(*centre), (round(hs * 0.045), round(hs * 0.032)), angle, 0, 360,
                    _HAND, -1, cv2.LINE_AA)

    @staticmethod
    def _draw_fingers(img: np.ndarray, geo: tuple[np.ndarray, np.ndarray, float],
                      closure: float) -> None:
        """Four fingers and a thumb; they shorten (curl) as the hand closes."""
        import cv2

        centre, d, hs = geo
        side = np.array([-d[1], d[0]])
        length = hs * 0.065 * (1.0 - 0.75 * closure)
        width = max(2, round(hs * 0.012))
        for k in (-1.5, -0.5, 0.5, 1.5):
            base = centre + d * hs * 0.04 + side * k * hs * 0.015
            tip = base + d * length + side * k * hs * 0.004
            cv2.line(img, _pt(*base), _pt(*tip), _FINGER, width, cv2.LINE_AA)
        base = centre + side * hs * 0.03
        tip = base + (side * (1.0 - closure) + d * (0.3 + closure)) * hs * 0.035
        cv2.line(img, _pt(*base), _pt(*tip), _FINGER, width, cv2.LINE_AA)

    # --- wrist cameras -----------------------------------------------------------

    def wrist(self, i: int, side: str) -> np.ndarray:
        import cv2

        sc = self.scene
        arm = sc.left if side == "left" else sc.right
        closure = float((sc.closure_left if side == "left" else sc.closure_right)[i])
        fwd = arm.forearm_dir[i] / max(float(np.linalg.norm(arm.forearm_dir[i])), 1e-9)
        up = np.array([0.0, 0.0, 1.0]) - fwd * fwd[2]
        up = up / max(float(np.linalg.norm(up)), 1e-9)
        right = np.cross(fwd, up)
        img = np.full((HEIGHT, WIDTH, 3), _WALL, np.uint8)
        horizon = int(np.clip(HEIGHT / 2 - WRIST_FOCAL * fwd[2] / max(np.hypot(*fwd[:2]), 0.1),
                              0, HEIGHT))
        img[horizon:] = _TABLE
        rel = sc.can[i] - (arm.hand[i] - WRIST_BACK * fwd)
        depth = float(rel @ fwd)
        if depth > 0.04:
            s = WRIST_FOCAL / depth
            cu, cv_ = WIDTH / 2 + s * float(rel @ right), HEIGHT / 2 - s * float(rel @ up)
            w, h = s * CAN_RADIUS, s * CAN_HALF_HEIGHT
            cv2.rectangle(img, _pt(cu - w, cv_ - h), _pt(cu + w, cv_ + h), _CAN, -1)
        elif np.linalg.norm(rel) < WRIST_BACK + 0.05:
            img[:] = _CAN_SIDE  # the can fills the view
        reach = round(closure * WIDTH * 0.35)
        for y in (HEIGHT // 5, 2 * HEIGHT // 5, 3 * HEIGHT // 5):
            cv2.rectangle(img, (0, y - 18), (40 + reach, y + 18), _FINGER, -1)
        cv2.rectangle(img, (WIDTH - 40 - reach // 2, HEIGHT // 2 - 22), (WIDTH, HEIGHT // 2 + 22),
                      _FINGER, -1)
        return img
