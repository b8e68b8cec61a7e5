"""Accuracy of the assessment on real G1 episodes that calibrated nothing.

The setting of a real station: the experts are smoother than the operators they judge,
and the episodes judged calibrated neither the thresholds nor the references.

- **Experts**: the ``N_EXPERTS`` (5) episodes of the real dataset with the least
  stillness (fraction of still steps, idle ends included). They calibrate the
  thresholds (``calibration.calibrate_episodes``) and give the references
  (``reference_choice.choose``, the task's captions from the first one's hand).
- **Judged**: the other 7 episodes, clean, and three variants of each that an operator
  of another session produces and that are still clean: long idle ends (2.5 s before,
  3.5 s after, holding the pose with tracking drift), a slower pace (0.8x) and a
  faster one (1.25x).
- **Defects** injected into each judged episode (``defects_real``): tremor while
  moving (6 Hz, 0.05 rad), tremor in place (5 Hz, 0.02 rad on a held arm for 3 s),
  chatter, a 6 s stall, a joint pinned at its limit, a time-warped partial retrace
  with wobble (back at 0.75x, forward at 1.25x, and back at 1.3x, forward at 0.7x), a
  recording cut at half, and a compound take (tremor, chatter, limit and stall in one).

A defect is **found** when the report holds a major evidence item of the right kind
(``KINDS``) whose window overlaps the injected one. A case **should fail** when it is
incomplete (cut) or carries four defects; every other case should pass (the method's
verdict: pass while major errors <= 3 and the plan is complete). ``bench/bench_accuracy.py``
prints the figures; ``tests/unit/test_accuracy_real.py`` asserts their floors.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from defects_real import (
    TIMING_INJECTORS,
    Injected,
    _copy,
    _taper,
    chatter,
    pin_to_limit,
    stall,
    tremor,
)

from dqaf_tui.analysis.calibration import calibrate_episodes
from dqaf_tui.analysis.metrics import MetricInput
from dqaf_tui.analysis.metrics.static import StaticFraction
from dqaf_tui.analysis.pipeline import Backends, assess
from dqaf_tui.analysis.progress import KinematicProgress
from dqaf_tui.analysis.reference_choice import choose
from dqaf_tui.episode import Episode
from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.robots import ARMS, BodyPart
from dqaf_tui.task import Reference, ReferenceFrame, Task

N_EXPERTS = 5
N_REFERENCES = 3
PLAN = ["Reach the bottle with the right hand", "Grasp the bottle", "Lift the bottle",
        "Put the bottle back down", "Release it and retract the arm"]
#: Evidence metrics that count as finding each defect kind.
KINDS: dict[str, tuple[str, ...]] = {
    "tremor": ("ldlj",), "tremor_in_place": ("ldlj",), "chatter": ("gripper_chatter",),
    "stall": ("static_fraction", "stall"), "saturation": ("action_saturation",),
    "retrace": ("backtracking", "progress_drop"), "cut": ("incomplete",),
}
TELEMETRY_KINDS = ("tremor", "tremor_in_place", "chatter", "stall", "saturation")


@dataclass(frozen=True)
class Case:
    """One judged episode: ``kind`` is ``clean`` or a defect kind (``compound``: four)."""

    label: str
    kind: str
    episode: Episode
    windows: tuple[tuple[str, float, float], ...] = ()   # (kind, t_start, t_end)
    should_fail: bool = False


@dataclass
class Outcome:
    case: Case
    report: Assessment
    found: dict[str, bool] = field(default_factory=dict)   # per injected window

    @property
    def majors(self) -> list[Evidence]:
        return [e for e in self.report.evidence
                if e.severity == "major" and e.status == "exceed"]


def stillness(ep: Episode) -> float:
    """Fraction of the episode's still steps (the static fraction's ``still``)."""
    ev = StaticFraction().steps(MetricInput.from_episode(ep))
    return float(ev.arrays["still"].mean())


def split(episodes: Sequence[Episode]) -> tuple[list[Episode], list[Episode]]:
    """(experts: the ``N_EXPERTS`` least still, judged: the others), each in index order."""
    ranked = sorted(range(len(episodes)), key=lambda i: (stillness(episodes[i]), i))
    chosen = set(ranked[:N_EXPERTS])
    return ([e for i, e in enumerate(episodes) if i in chosen],
            [e for i, e in enumerate(episodes) if i not in chosen])


def captions(ref: Episode) -> list[ReferenceFrame]:
    """Plan step starts on the reference from its right hand: grasp when the hand
    closes (closure above 0.5 after having been below 0.4), release when it opens."""
    c = ref.hand_closure(BodyPart.RIGHT_HAND, "state")
    t = ref.t - ref.t[0]
    opened = int(np.argmax(c < 0.4))
    g = opened + int(np.argmax(c[opened:] > 0.5))
    r = g + int(np.argmax(c[g:] < 0.4))
    starts = [0.0, max(t[g] - 1.0, 0.1), t[g] + 0.5, 0.5 * (t[g] + 0.5 + t[r]), t[r]]
    return [ReferenceFrame(t=round(float(s), 3), subtask=k + 1, caption=PLAN[k])
            for k, s in enumerate(starts)]


@dataclass
class Setting:
    experts: list[Episode]
    judged: list[Episode]
    references: list[Episode]
    task: Task
    backends: Backends


def setting(episodes: Sequence[Episode], experts_at: Sequence[int] | None = None
            ) -> Setting:
    """Calibrate on the smoothest experts (or those at ``experts_at``), references
    chosen among them."""
    if experts_at is None:
        experts, judged = split(episodes)
    else:
        experts = [e for i, e in enumerate(episodes) if i in set(experts_at)]
        judged = [e for i, e in enumerate(episodes) if i not in set(experts_at)]
    th = calibrate_episodes(experts, [e.id for e in experts])
    refs = choose(experts, N_REFERENCES)
    task = Task(name="pick_bottle", description="Pick up the yellow bottle on the table.",
                robot="g1_inspire", plan=PLAN, thresholds=th,
                reference=Reference(frames=captions(refs[0])))
    return Setting(experts, judged, refs, task, Backends(semantic=KinematicProgress(refs, task)))


# --- clean variants -----------------------------------------------------------------

def _hold(row: np.ndarray, n: int, cols: np.ndarray, rng: np.random.Generator
          ) -> np.ndarray:
    """``n`` copies of ``row`` whose ``cols`` drift (0.001 rad steps) and come back."""
    out = np.repeat(row[None], n, axis=0)
    walk = np.cumsum(rng.normal(0.0, 0.001, (n, cols.size)), axis=0)
    walk -= np.linspace(0.0, 1.0, n)[:, None] * walk[-1]
    out[:, cols] += walk
    return out


def idle_ends(ep: Episode, lead: float = 2.5, tail: float = 3.5, seed: int = 0) -> Episode:
    """The operator waits ``lead`` s before starting and ``tail`` s before stopping."""
    rng = np.random.default_rng(seed)
    cols = ep.robot.columns(ARMS)
    a, b = round(lead * ep.fps), round(tail * ep.fps)
    parts = {}
    for name in ("command", "state"):
        arr = getattr(ep, name)
        parts[name] = np.concatenate([_hold(arr[0], a, cols, rng), arr,
                                      _hold(arr[-1], b, cols, rng)])
    t = np.arange(len(parts["command"]), dtype=np.float64) / ep.fps
    return _copy(ep, parts["state"], parts["command"], t, suffix="+idle")


def paced(ep: Episode, speed: float) -> Episode:
    """The same motion at ``speed`` times the pace (0.8: 25 % longer)."""
    t = ep.t - ep.t[0]
    n = round(len(t) / speed)
    src = np.arange(n) * speed / ep.fps
    arrs = [np.stack([np.interp(src, t, a[:, j]) for j in range(a.shape[1])], axis=1)
            for a in (ep.state, ep.command)]
    return _copy(ep, arrs[0], arrs[1], np.arange(n) / ep.fps, suffix=f"+pace{speed:g}")


# --- defects --------------------------------------------------------------------------

def tremor_in_place(ep: Episode, at: float, seconds: float = 3.0, amplitude: float = 0.02,
                    freq: float = 5.0) -> Injected:
    """The arms hold their pose at ``at`` for ``seconds`` (the episode grows) while three
    right-arm joints tremble at ``freq`` Hz, ``amplitude`` rad."""
    held = stall(ep, at, seconds, drift=0.0).episode
    t = held.t - held.t[0]
    i0 = int(np.searchsorted(t, at)) + 1
    t0 = float(t[min(i0, len(t) - 1)])
    env = _taper(t, t0, t0 + seconds, 0.2)
    cmd, state = held.command.copy(), held.state.copy()
    for k, name in enumerate(("kRightShoulderPitch", "kRightElbow", "kRightWristPitch")):
        j = held.robot.joint_names.index(name)
        wave = amplitude * env * np.sin(2 * np.pi * freq * t + 0.7 * k)
        cmd[:, j] += wave
        state[:, j] += wave
    out = replace(held, id=ep.id + "+tremor_in_place", command=cmd, state=state)
    return Injected(out, "ldlj", t0, t0 + seconds, f"{freq:g} Hz, {amplitude:g} rad, held")


def moving_at(ep: Episode, fraction: float, back: float = 2.25) -> float:
    """The time nearest ``fraction`` of the episode after which the arms have moved
    most over the previous ``back`` s (where a retrace has something to retrace)."""
    t = ep.t - ep.t[0]
    arm = ep.arms("command")
    path = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(arm, axis=0), axis=1))]
    k = round(back * ep.fps)
    lo, hi = int(0.25 * len(t)), int(0.8 * len(t))
    cand = np.arange(max(lo, k), hi)
    moved = path[cand] - path[cand - k]
    near = np.abs(t[cand] - fraction * ep.duration) <= 1.5
    pick = cand[near][int(np.argmax(moved[near]))] if near.any() else cand[np.argmax(moved)]
    return float(t[pick])


def defect_cases(ep: Episode) -> list[Case]:
    """Every defect kind injected into ``ep`` (module docstring)."""
    d = ep.duration
    cases = []

    def one(kind: str, inj: Injected, fail: bool = False) -> None:
        cases.append(Case(inj.episode.id, kind, inj.episode,
                          ((kind, inj.t_start, inj.t_end),), fail))

    one("tremor", tremor(ep, 0.35 * d))
    one("tremor_in_place", tremor_in_place(ep, 0.5 * d))
    one("chatter", chatter(ep, 0.45 * d))
    one("stall", stall(ep, 0.5 * d))
    one("saturation", pin_to_limit(ep, 0.4 * d))
    retrace = TIMING_INJECTORS["retrace"]
    for back, fwd, frac in ((0.75, 1.25, 0.4), (1.3, 0.7, 0.6)):
        inj = retrace(ep, moving_at(ep, frac), speed_back=back, speed_forward=fwd)
        cases.append(Case(f"{inj.episode.id}{back:g}/{fwd:g}", "retrace", inj.episode,
                          (("retrace", inj.t_start, inj.t_end),)))
    one("cut", TIMING_INJECTORS["cut"](ep, 0.5), fail=True)
    cases.append(compound(ep))
    return cases


def compound(ep: Episode) -> Case:
    """Tremor, chatter, a pinned joint and a stall in one take (should fail)."""
    d = ep.duration
    # placed so that each defect lies whole inside the shortest (9.7 s) episode
    steps: list[tuple[str, Callable[[Episode, float], Injected], float]] = [
        ("saturation", pin_to_limit, 0.62), ("chatter", chatter, 0.45),
        ("tremor", tremor, 0.1)]
    cur, windows = ep, []
    for kind, fn, frac in steps:
        inj = fn(cur, frac * d)
        cur = inj.episode
        windows.append((kind, inj.t_start, inj.t_end))
    s = stall(cur, 0.32 * d)
    shift = s.t_end - s.t_start
    windows = [(k, a + shift if a >= s.t_start else a, b + shift if a >= s.t_start else b)
               for k, a, b in windows] + [("stall", s.t_start, s.t_end)]
    return Case(ep.id + "+compound", "compound", s.episode, tuple(windows), True)


def cases(judged: Sequence[Episode]) -> list[Case]:
    out = []
    for ep in judged:
        out += [Case(ep.id, "clean", ep), Case(ep.id + "+idle", "clean", idle_ends(ep)),
                Case(ep.id + "+slow", "clean", paced(ep, 0.8)),
                Case(ep.id + "+fast", "clean", paced(ep, 1.25))]
    for ep in judged:
        out += defect_cases(ep)
    return out


# --- judging --------------------------------------------------------------------------

def found(report: Assessment, kind: str, t0: float, t1: float) -> bool:
    """A major item of ``kind``'s metrics overlapping ``[t0, t1]``."""
    return any(e.metric in KINDS[kind] and e.severity == "major" and e.status == "exceed"
               and e.t_start < t1 and t0 < e.t_end for e in report.evidence)


def judge(s: Setting, todo: Sequence[Case]) -> list[Outcome]:
    out = []
    for c in todo:
        r = assess(c.episode, s.task, s.backends)
        out.append(Outcome(c, r, {f"{k}@{a:.1f}": found(r, k, a, b) for k, a, b in c.windows}))
    return out


@dataclass(frozen=True)
class Figures:
    clean_without_major: float
    clean_n: int
    recall: dict[str, float]          # per defect kind
    telemetry_recall: float
    verdict_precision: float
    verdict_recall: float
    incomplete_failed: float


def figures(outcomes: Sequence[Outcome]) -> Figures:
    clean = [o for o in outcomes if o.case.kind == "clean"]
    hits: dict[str, list[bool]] = {}
    for o in outcomes:
        for (kind, _, _), ok in zip(o.case.windows, o.found.values(), strict=True):
            hits.setdefault(kind, []).append(ok)
    tele = [h for k in TELEMETRY_KINDS for h in hits.get(k, [])]
    failed = [o for o in outcomes if o.report.verdict == "fail"]
    should = [o for o in outcomes if o.case.should_fail]
    cut = [o for o in outcomes if o.case.kind == "cut"]
    return Figures(
        clean_without_major=sum(not o.majors for o in clean) / max(len(clean), 1),
        clean_n=len(clean),
        recall={k: sum(v) / len(v) for k, v in sorted(hits.items())},
        telemetry_recall=sum(tele) / max(len(tele), 1),
        verdict_precision=sum(o.case.should_fail for o in failed) / max(len(failed), 1),
        verdict_recall=sum(o.report.verdict == "fail" for o in should) / max(len(should), 1),
        incomplete_failed=sum(o.report.verdict == "fail" for o in cut) / max(len(cut), 1))
