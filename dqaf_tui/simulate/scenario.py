"""One simulated episode: the specification and the arrays it produces (no file I/O).

Pipeline, per episode (each stage in its own module):

1. ``motion``: the keyframes of a clean pick with this episode's timing and poses;
2. ``defects``: timing defects edit the keyframes (stall, backtrack, incomplete);
3. the keyframes are sampled at ``t = idx / fps``; the operator's jitter, tremor and
   drift (``noise``) are added to both arms' IK targets; signal defects (jerk, saturation,
   chatter) alter the targets inside their windows;
4. ``pipeline``: IK clamp to the URDF limits, the recorder's 4-tap filter -> the
   recorded arm command; the hands' closure -> joint values (``hands``);
5. tracking: measured arm = lagged command + offset + noise; measured hand closure
   = lagged command, capped by the can while it is held (``scene``);
6. values rounded to ``decimals`` places, as the recorded JSON will hold them.

Random streams are split per stage (``SeedSequence(seed).spawn``): an episode with a
defect has the same poses, timing and noise as the same seed without it; only the
motion in and after the defect's window differs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from dqaf_tui.robots import ARMS, BodyPart, HandType, RobotProfile, g1_profile
from dqaf_tui.simulate import defects as dfx
from dqaf_tui.simulate.defects import Cause, Defect, DefectKind
from dqaf_tui.simulate.hands import hand_qpos, min_closure
from dqaf_tui.simulate.motion import EXPERT, LEFT_REST, OPERATOR, PLAN, Timeline, pick_timeline
from dqaf_tui.simulate.noise import Wobble, smooth_noise, wobble
from dqaf_tui.simulate.pipeline import clamp, first_order_lag, moving_filter, track
from dqaf_tui.simulate.scene import Scene, build_scene

Skill = Literal["expert", "operator"]


class SpecError(ValueError):
    """The episode specification cannot be simulated (e.g. a window past the end)."""


def default_text() -> dict[str, str]:
    """The ``text`` block the recorder writes for the pick task."""
    steps = "; ".join(f"step{i}: {s}" for i, s in enumerate(PLAN, 1))
    return {"goal": "Pick up the can on the table.",
            "desc": "Pick up the red can with the right hand, lift it, put it back on its "
                    "spot, release it and retract the arm.",
            "steps": steps}


@dataclass(frozen=True)
class EpisodeSpec:
    """Everything that determines one simulated episode (same spec -> same bytes)."""

    seed: int = 0
    fps: float = 30.0
    duration: float | None = None  # seconds of the clean motion; None: the operator's pace
    defects: tuple[Defect, ...] = ()
    hand: HandType = HandType.INSPIRE
    cameras: tuple[str, ...] = ("color_0",)
    images: bool = True
    image_every: int = 1  # > 1: images on every k-th frame only (the others record None)
    style: Literal["incremental", "at_once"] = "incremental"
    keys: Literal["ee", "avp"] = "ee"
    skill: Skill = "operator"
    jpeg_quality: int = 50
    jpeg_optimize: bool = True
    decimals: int | None = 6
    text: dict[str, str] | None = field(default=None, hash=False)


@dataclass
class SimulatedEpisode:
    """The arrays of one episode, in the robot profile's column layout."""

    spec: EpisodeSpec
    robot: RobotProfile
    t: np.ndarray
    state: np.ndarray
    command: np.ndarray
    subtask: np.ndarray           # (N,) plan step being worked on (ground truth)
    step_starts: dict[int, float]  # first time each plan step is worked on
    causes: list[Cause]
    scene: Scene

    @property
    def n_frames(self) -> int:
        return len(self.t)

    @property
    def label(self) -> str:
        return "bad" if self.causes else "good"

    def recorder_groups(self, i: int) -> tuple[dict[str, list[float]], dict[str, list[float]]]:
        """Frame ``i``'s ``states`` and ``actions`` as the recorder's qpos lists."""
        sl = self.robot.slices()
        keys = {BodyPart.LEFT_ARM: "left_arm", BodyPart.RIGHT_ARM: "right_arm",
                BodyPart.LEFT_HAND: "left_ee", BodyPart.RIGHT_HAND: "right_ee"}
        out = []
        for arr in (self.state, self.command):
            out.append({name: (arr[i, sl[p]].tolist() if p in sl else [])
                        for p, name in keys.items()})
        return out[0], out[1]


def _apply_timing(tl: Timeline, defects: tuple[Defect, ...], rng: np.random.Generator,
                  ) -> list[Cause]:
    """Apply stall/backtrack (automatic windows first, then given ones in time order),
    then incomplete; return the windows as they lie in the final episode."""
    causes: list[Cause] = []

    def shift(at: float, dt: float) -> None:
        for k, c in enumerate(causes):
            causes[k] = Cause(c.kind, c.t_start + dt if c.t_start >= at else c.t_start,
                              c.t_end + dt if c.t_end > at else c.t_end)

    timing = [d for d in defects if d.kind in dfx.TIMING_KINDS]
    order = [d for d in timing if not d.has_window] + sorted(
        (d for d in timing if d.has_window), key=lambda d: float(d.start or 0.0))
    for d in order:
        s, e = (d.start, d.end) if d.has_window else dfx.auto_window(d.kind, tl, rng)
        assert s is not None and e is not None
        if s >= tl.duration:
            raise SpecError(f"defect {d}: starts at {s:g} s, after the motion ends "
                            f"({tl.duration:.2f} s)")
        shift(s, e - s)
        try:
            (dfx.stall if d.kind is DefectKind.STALL else dfx.backtrack)(tl, s, e)
        except ValueError as err:
            raise SpecError(f"defect {d}: {err}") from None
        causes.append(Cause(d.kind, s, e))
    cuts = [d for d in defects if d.kind is DefectKind.INCOMPLETE]
    if len(cuts) > 1:
        raise SpecError("at most one incomplete defect per episode")
    for d in cuts:
        s, e = (d.start, d.end) if d.has_window else dfx.auto_window(d.kind, tl, rng)
        assert s is not None and e is not None
        if s >= tl.duration:
            raise SpecError(f"defect {d}: the motion already ends at {tl.duration:.2f} s")
        late = [c for c in causes if c.t_end > s]
        if late:
            raise SpecError(f"defect {d}: the episode would end inside the "
                            f"{late[0].kind} window")
        dfx.incomplete(tl, s, e)
        causes.append(Cause(d.kind, s, e))
    return causes


def _apply_signals(defects: tuple[Defect, ...], tl: Timeline, t: np.ndarray,
                   arm: np.ndarray, closure: np.ndarray, levels: tuple[float, float],
                   lower: np.ndarray, upper: np.ndarray, fps: float,
                   rng: np.random.Generator) -> list[Cause]:
    """Apply jerk, chatter and saturation in place to the right arm's IK targets (N, 7)
    and the right hand's closure (N,); ``levels`` = (open, grasp) closure."""
    causes = []
    end = len(t) / fps
    for d in sorted((d for d in defects if d.kind in dfx.SIGNAL_KINDS),
                    key=lambda d: d.kind.value):
        if not d.has_window:
            s, e = dfx.auto_window(d.kind, tl, rng)
            d = Defect(d.kind, s, e, d.amplitude, d.frequency, d.joints)
        assert d.start is not None and d.end is not None
        if d.end > end + 1e-9:
            raise SpecError(f"defect {d}: ends after the episode ({end:.2f} s)")
        if d.kind is DefectKind.JERK:
            dfx.jerk(arm, t, d, fps, rng)
        elif d.kind is DefectKind.CHATTER:
            dfx.chatter(closure, t, d, levels[0], levels[1] + rng.uniform(0.0, 0.08), rng)
        else:
            if d.joints is not None and not all(0 <= j < 7 for j in d.joints):
                raise SpecError(f"defect {d}: joints are right-arm indices 0..6")
            dfx.saturation(arm, t, d, lower, upper, fps)
        causes.append(Cause(d.kind, d.start, d.end))
    return causes


def simulate_episode(spec: EpisodeSpec) -> SimulatedEpisode:
    """Simulate the arrays of one episode (see the module docstring)."""
    if not (np.isfinite(spec.fps) and 1.0 <= spec.fps <= 500.0):
        raise SpecError(f"fps must be in [1, 500], got {spec.fps:g}")
    if spec.image_every < 1:
        raise SpecError(f"image_every must be >= 1, got {spec.image_every}")
    if spec.duration is not None and not (np.isfinite(spec.duration) and spec.duration >= 0.5):
        raise SpecError(f"duration must be at least 0.5 s, got {spec.duration:g}")
    r_motion, r_noise, r_defect, r_track = (np.random.default_rng(s) for s in
                                            np.random.SeedSequence(spec.seed).spawn(4))
    style = EXPERT if spec.skill == "expert" else OPERATOR
    tl = pick_timeline(r_motion, style, spec.duration)
    grasp_arm = tl.named("settle").arm
    c_open, c_grasp = tl.named("reach").closure, tl.named("hold").closure
    causes = _apply_timing(tl, spec.defects, r_defect)
    fps = spec.fps
    n = max(round(tl.duration * fps), 1)
    t = np.arange(n) / fps
    arm_r, closure_r, subtask = tl.sample(t)
    steps = tl.step_starts()

    if spec.skill == "expert":
        wob = Wobble(r_noise.uniform(0.0018, 0.0024), r_noise.uniform(0.0015, 0.0025), 0.0015)
    else:
        wob = Wobble(r_noise.uniform(0.002, 0.0028), r_noise.uniform(0.002, 0.005),
                     r_noise.uniform(0.002, 0.004))
    arm_r = arm_r + wobble(r_noise, n, 7, fps, wob)
    arm_l = (LEFT_REST + r_noise.normal(0.0, 0.01, 7)
             + wobble(r_noise, n, 7, fps, wob.scaled(0.6)))
    closure_r = closure_r + smooth_noise(r_noise, n, 1, fps, 0.004, 0.15)[:, 0]
    closure_l = c_open + 0.01 + smooth_noise(r_noise, n, 1, fps, 0.003, 0.3)[:, 0]

    robot = g1_profile(spec.hand)
    lower, upper = robot.limits()
    right_cols = robot.columns((BodyPart.RIGHT_ARM,))
    causes += _apply_signals(spec.defects, tl, t, arm_r, closure_r, (c_open, c_grasp),
                             lower[right_cols], upper[right_cols], fps, r_defect)

    arms_ik = np.hstack([arm_l, arm_r])
    arm_cols = robot.columns(ARMS)
    cmd_arms = moving_filter(clamp(arms_ik, lower[arm_cols], upper[arm_cols]))
    floor = min_closure(spec.hand)
    closure_r = np.clip(closure_r, floor, 1.0)
    closure_l = np.clip(closure_l, floor, 1.0)
    st_arms = track(cmd_arms, fps, 0.06, r_track, 0.004, 0.0005,
                    lower[arm_cols], upper[arm_cols])
    lag_r = first_order_lag(closure_r, fps, 0.1) + r_track.normal(0.0, 0.002, n)
    lag_l = first_order_lag(closure_l, fps, 0.1) + r_track.normal(0.0, 0.002, n)
    scene = build_scene(st_arms[:, :7], st_arms[:, 7:], np.clip(lag_l, floor, 1.0),
                        np.clip(lag_r, floor, 1.0), grasp_arm, c_grasp - 0.05)

    command = np.zeros((n, robot.dim))
    state = np.zeros((n, robot.dim))
    command[:, arm_cols] = cmd_arms
    state[:, arm_cols] = st_arms
    sl = robot.slices()
    for part, c_cmd, c_st in ((BodyPart.LEFT_HAND, closure_l, scene.closure_left),
                              (BodyPart.RIGHT_HAND, closure_r, scene.closure_right)):
        if part in sl:
            model = robot.hand_models.get(part)
            command[:, sl[part]] = hand_qpos(spec.hand, model, c_cmd)
            state[:, sl[part]] = hand_qpos(spec.hand, model, c_st)
    if spec.decimals is not None:
        command = np.round(command, spec.decimals) + 0.0  # + 0.0 turns -0.0 into 0.0
        state = np.round(state, spec.decimals) + 0.0
    end = n / fps  # windows end with the recording (an incomplete one is frame-rounded)
    causes = sorted((Cause(c.kind, min(c.t_start, end), min(c.t_end, end)) for c in causes),
                    key=lambda c: (c.t_start, c.kind.value))
    return SimulatedEpisode(spec=spec, robot=robot, t=t, state=state, command=command,
                            subtask=subtask.astype(int), step_starts=steps, causes=causes,
                            scene=scene)
