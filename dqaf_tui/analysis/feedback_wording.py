"""The words of a template feedback item: what happened, where, and what to change.

- ``what`` gives the window, the step as ``during "<step>"`` (lower-case initial: reads
  for any plan wording) and the value against its threshold; ``change`` is advice for
  the metric *and* the kind of step (reach, grasp, carry, place, release: from its
  verb, :func:`action_of`), naming the step's or task's object (``the can``,
  :func:`object_of`). A near-threshold risk is worded as a margin ("smooth enough, but
  only just"), not as a fault.
- A saturation item names the joints at their limits (``evidence.joints_of``) and,
  when they are all of one part (wrist, elbow, shoulder), coaches that part.
- Numbers: a value and its threshold get up to two more decimals where they would read
  the same ("13.12 (limit 13.10)", not "13.1 (limit 13.1)"); a run's value is its worst
  segment's, and says so.

:data:`WRITERS` maps each metric to its writer; :func:`generic_text` serves any other.
The order of the items, the coaching sentences and the summary are ``feedback``'s.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from dqaf_tui.analysis.evidence import joints_of, seconds_text
from dqaf_tui.report import Evidence

_BODY = {"arm", "arms", "hand", "hands", "gripper", "fingers", "finger", "wrist", "elbow",
         "robot", "table", "surface", "floor", "ground", "shelf", "it"}
_STOP = ("with|on|in|to|from|into|onto|at|and|using|by|back|down|up|off|over|under|for|"
         "then|toward|towards")
_OBJECT = re.compile(r"\b(?:the|a|an)\s+((?:[\w-]+\s+){0,2}?[\w-]+)"
                     rf"(?=\s+(?:{_STOP})\b|[.,;!]|$)", re.IGNORECASE)
_ACTIONS = (("release", ("release", "let go", "open the hand", "drop", "retract", "return")),
            ("place", ("put", "place", "set", "lower", "insert", "stack", "hang")),
            ("grasp", ("grasp", "grab", "grip", "pick", "take", "close the hand", "hold")),
            ("carry", ("lift", "raise", "carry", "move", "transport", "bring", "pour")),
            ("reach", ("reach", "approach", "go to", "extend")))


def action_of(step: str) -> str:
    """The kind of a plan step from its wording: reach, grasp, carry, place, release or
    other (the first verb phrase found wins, in the order listed in ``_ACTIONS``)."""
    low = f" {step.lower()} "
    hits = [(low.find(f" {w}"), kind) for kind, words in _ACTIONS for w in words
            if f" {w}" in low]
    return min(hits)[1] if hits else "other"


def object_of(*texts: str) -> str:
    """The first object noun phrase (``the can``) in the texts, else ``the object``."""
    for text in texts:
        for m in _OBJECT.finditer(text or ""):
            words = m.group(1).lower().split()
            if words and words[-1] not in _BODY and words[0] not in _BODY:
                return "the " + " ".join(words)
    return "the object"


def step_text(step: str) -> str:
    """Plan step with a lower-case initial (acronyms kept): ``Grasp the can`` ->
    ``grasp the can``."""
    step = step.strip().rstrip(".")
    first = step.split(" ", 1)[0]
    return step if first.isupper() and len(first) > 1 else step[:1].lower() + step[1:]


@dataclass
class Ctx:
    """What the wording of one item needs."""

    e: Evidence
    plan: list[str]
    step: str          # plan step text, lower-case initial, "" without one
    kind: str          # action_of(step)
    obj: str
    when: str          # "Between 12.5 s and 17.5 s"
    during: str        # ', during "grasp the can",' or ","
    near: bool
    cut: bool = False  # the recorder stopped writing before it closed the file

    def vs(self, thr: str) -> str:
        """The threshold clause: `` (limit X)``, or ``, close to the limit of X``."""
        return f", close to the limit of {thr}" if self.near else f" (limit {thr})"

    def pair(self, nd: int = 1, pct: bool = False, unit: str = "") -> str:
        """The value and its threshold clause, with as many more decimals (up to two
        more) as it takes for two different numbers not to read the same (13.12 against
        13.1, not "13.1 (limit 13.1)"). The value of a run over several segments is its worst
        segment's, and says so ("100 % of the time in its worst segment")."""
        value, thr = self.e.value, self.e.threshold
        fmt = _pct_n if pct else _num
        for k in range(nd, nd + 3):
            if value is None or thr is None or value == thr or fmt(value, k) != fmt(thr, k):
                break
        worst = " in its worst segment" if len(self.e.segments) > 1 else ""
        return f"{fmt(value, k)}{unit}{worst}{self.vs(fmt(thr, k))}"


def _pct_n(x: float | None, nd: int = 0) -> str:
    return "?" if x is None else f"{100 * x:.{nd}f} %"


def _num(x: float | None, nd: int = 1) -> str:
    return "?" if x is None else f"{x:.{nd}f}"


def _pick(kind: str, options: dict[str, str]) -> str:
    return options.get(kind, options["other"])  # advice for the kind of step


_JOINT_ADVICE = {
    "wrist": "Keep the robot's wrist off its stop: turn your own wrist back toward neutral "
             "and angle the whole arm instead of twisting the wrist further.",
    "elbow": "Keep the robot's elbow off its stop: do not straighten or fold your arm all "
             "the way; move the robot closer to {obj} or further from it instead.",
    "shoulder": "Keep the robot's shoulder off its stop: do not raise or swing your upper "
                "arm that far; move the robot closer to {obj} instead.",
}


JOINT_TIME = " of the arm joints' time"


def _joint_part(joints: Sequence[tuple[str, float]]) -> str | None:
    """The body part every named joint belongs to (wrist, elbow, shoulder), if one."""
    parts = {next((p for p in _JOINT_ADVICE if p in name), None) for name, _ in joints}
    return parts.pop() if len(parts) == 1 else None


def _saturation(c: Ctx) -> tuple[str, str]:
    joints = joints_of(c.e.detail)[:3]
    if joints:
        named = [f"the {name} ({seconds_text(sec)})" for name, sec in joints]
        listed = named[0] if len(named) == 1 else ", ".join(named[:-1]) + " and " + named[-1]
        were = "was at its limit" if len(named) == 1 else "were at their limits"
        what = (f"{c.when}{c.during} {listed} {were}: saturation "
                f"{c.pair(0, pct=True, unit=JOINT_TIME)}.")
        part = _joint_part(joints)
        if part is not None:
            return what, _JOINT_ADVICE[part].format(obj=c.obj)
    else:
        what = (f"{c.when}{c.during} the arm commands were at a joint limit "
                f"{c.pair(0, pct=True, unit=' of the time')}.")
    return what, _pick(c.kind, {
        "reach": f"Reach {c.obj} without stretching the arm: step the robot closer or start "
                 "from a more central posture, so no joint has to go to its stop.",
        "grasp": f"Approach {c.obj} with the wrist near the middle of its range, not twisted "
                 "to its stop; turn your own wrist less.",
        "carry": f"Lift {c.obj} with the elbow bent and the wrist neutral; do not raise it "
                 "to the end of the arm's reach.",
        "place": f"Lower {c.obj} by bending the elbow rather than straightening the arm fully.",
        "release": "Retract the arm toward a relaxed pose instead of pushing it past its range.",
        "other": "Keep every joint away from its limit: move your own arm within a "
                 "comfortable middle range."})


def _ldlj(c: Ctx) -> tuple[str, str]:
    how = ("the arm motion was smooth enough, but only just" if c.near
           else "the arm motion was jerky")
    what = (f"{c.when}{c.during} {how}: jerkiness score (LDLJ, higher is jerkier) "
            f"{c.pair()}.")
    return what, _pick(c.kind, {
        "reach": f"Reach for {c.obj} in one steady movement: speed up gently, keep an even "
                 "speed and slow down as you arrive, instead of correcting in small jolts.",
        "grasp": f"Make the last few centimetres to {c.obj} slow and steady, and stop the arm "
                 "before closing the hand.",
        "carry": f"Lift and move {c.obj} in one smooth, continuous motion at an even speed.",
        "place": f"Lower {c.obj} slowly and evenly; slow down well before it touches down.",
        "release": "Retract the arm smoothly after opening the hand, without a sudden pull.",
        "other": "Move in smooth, continuous motions at an even speed; avoid sudden starts "
                 "and stops."})


def _chatter(c: Ctx) -> tuple[str, str]:
    n = round((c.e.value or 0.0) * max(c.e.t_end - c.e.t_start, 0.0))
    # a run's value is its worst segment's rate: no count over the whole window
    count = f"{n} times, " if n >= 2 and len(c.e.segments) <= 1 else ""
    what = (f"{c.when}{c.during} the hand switched between open and closed {count}"
            f"{c.pair(2, unit=' per second')}.")
    return what, _pick(c.kind, {
        "grasp": f"Close the hand once, fully, when the fingers surround {c.obj}; wait for "
                 "the grip before lifting.",
        "reach": f"Keep the hand open while reaching; close it once, when the fingers "
                 f"surround {c.obj}.",
        "carry": f"Keep the grip closed and steady while moving {c.obj}; hold your own "
                 "fingers still.",
        "place": f"Hold the grip until {c.obj} rests on the surface, then open the hand once.",
        "release": "Open the hand once, fully, and keep it open while retracting.",
        "other": "Open or close the hand only when you mean to, once and fully, and keep "
                 "your fingers still in between."})


def _static(c: Ctx) -> tuple[str, str]:
    what = (f"{c.when}{c.during} the arms stood still "
            f"{c.pair(0, pct=True, unit=' of the time')}.")
    return what, _pick(c.kind, {
        "reach": f"Start moving toward {c.obj} without waiting; plan the path before you "
                 "start.",
        "grasp": f"Once the hand is at {c.obj}, close it without a long pause; adjust in "
                 "small continuous motions rather than stopping.",
        "carry": f"Lift {c.obj} as soon as the grip holds and keep the motion going.",
        "place": f"Put {c.obj} down in one continuous movement instead of hovering.",
        "release": "Open the hand and retract without pausing.",
        "other": "Keep the motion going; if you are unsure of the next move, slow down "
                 "instead of stopping."})


_REDO = {
    "grasp": "Make sure the grip on {obj} holds before moving on; if a grasp fails, "
             "re-approach from a short distance instead of starting over.",
    "carry": "Lift {obj} only once the grip is firm, then keep moving toward the goal and "
             "correct the path on the way instead of going back.",
    "place": "Keep lowering {obj} toward the target and correct its position on the way "
             "down instead of lifting it again.",
    "other": "Carry on from where you are instead of returning to an earlier step; correct "
             "small errors in place.",
}


def regression_text(c: Ctx, to: str) -> tuple[str, str]:
    small = c.e.value is not None and abs(c.e.value) < 10  # as the evidence shows it
    pts = _num(c.e.value, 1 if small else 0)
    if c.e.metric == "backtracking" and to:
        frm = f" from \"{c.step}\"" if c.step else ""
        what = (f"{c.when} the task went backwards{frm} to \"{to}\" ({pts} progress "
                "points lost): part of it was undone and redone.")
    else:
        what = (f"{c.when}{c.during} progress fell back by {pts} points: the motion moved "
                "away from the demonstrated path.")
    return what, _pick(c.kind, _REDO).format(obj=c.obj)


def _stall(c: Ctx) -> tuple[str, str]:
    what = (f"{c.when}{c.during} there was no progress for {_num(c.e.value)} s "
            f"({_num(c.e.threshold, 0)} s allowed).")
    return what, _pick(c.kind, {
        "reach": f"Move toward {c.obj} without pausing; decide the approach before you start.",
        "grasp": f"If the hand does not close around {c.obj}, adjust its position in small "
                 "steps instead of waiting.",
        "carry": f"Once {c.obj} is held, lift it right away and keep it moving.",
        "place": f"Lower {c.obj} without hovering; small corrections can be made while moving.",
        "other": "Keep going; if you are unsure of the next move, slow down instead of "
                 "stopping."})


def _incomplete(c: Ctx) -> tuple[str, str]:
    last = step_text(c.plan[-1]) if c.plan else ""
    where = f" during \"{c.step}\"" if c.step else ""
    if c.cut:  # the file ends unclosed: what is missing was not recorded, maybe done
        return (f"The recording is cut off: it ends{where} at {_num(c.e.value, 0)} % "
                "progress, and the recorder never closed the file (it stopped writing), "
                "so the end of the task is missing from it.",
                "Redo the take. If the recording was not stopped on purpose, check the "
                "recorder: it stopped before it could close the file.")
    what = f"The task was not finished: the episode ended{where} at {_num(c.e.value, 0)} % progress"
    if last and c.step != last:
        what += f", before the last step, \"{last}\""
    change = (f"Carry on through the last step, \"{last}\", before stopping the recording."
              if last else "Finish the task before stopping the recording.")
    return what + ".", change


def _unusable(c: Ctx) -> tuple[str, str]:
    detail = c.e.detail[:1].upper() + c.e.detail[1:] if c.e.detail else "It is unusable"
    return (f"This take cannot be judged. {detail}.",
            "Redo the take: record it again from the start, and stop the recording only "
            "once the arm is back at rest.")


def _lead_out(c: Ctx) -> tuple[str, str]:
    what = (f"After the task the arms held still for {_num(c.e.value)} s before the "
            "recording stopped.")
    return what, ("Stop the recording once the arm is back at rest; the idle end can be "
                  "trimmed for training.")


def generic_text(c: Ctx) -> tuple[str, str]:
    what = (f"{c.when}{c.during} {c.e.metric.replace('_', ' ')} was "
            f"{_num(c.e.value, 3)}{c.vs(_num(c.e.threshold, 3))}.")
    return what, "Compare this part of the episode with the expert demonstration."


WRITERS: dict[str, Callable[[Ctx], tuple[str, str]]] = {
    "action_saturation": _saturation, "ldlj": _ldlj, "gripper_chatter": _chatter,
    "static_fraction": _static, "stall": _stall, "incomplete": _incomplete,
    "idle_lead_out": _lead_out, "unusable_recording": _unusable,
}
