"""Template feedback: what went wrong, where, and what to change, from the evidence alone.

The deterministic writer, also the fallback for invalid model-written items. Contract:

- A recording that cannot be judged (``unusable_recording``) gets one item only: what
  is wrong with it, and "redo"; nothing else measured in it means anything.
- Order (``method.md``): the task-completion gap (``incomplete``) first, then the other
  semantic anomalies (backtracking, progress drops, stalls), then threshold violations
  (``exceed``; major before minor), then near-threshold risks (``near``: per metric its
  closest one, metrics closest first). Ties by time. Every major item comes before
  every minor one (a minor regression read from the kinematic trace alone follows the
  major violations): a take that passes with major items lists those first, and the
  item limit never drops a major item for a minor one.
- At most ``max_items`` (5) items. Every item cites the ids of its evidence, its window
  is the evidence window clipped to ``[0, duration]``, its subtask the evidence's
  (``None`` when the plan is empty or the subtask lies outside it), its severity the
  evidence's (``minor`` for near risks).
- Wording: ``what`` gives the window, the step as ``during "<step>"`` (lower-case initial:
  reads for any plan wording) and value against threshold; ``change`` is advice for the
  metric *and* the kind of step (reach, grasp, carry, place, release: from its verb),
  naming the step's or task's object (``the can``), plus the coaching sentence with
  most of the metric's keywords, words or phrases (then the step's words; each
  sentence quoted once; none when no sentence has a keyword).
- Idle ends (status ``info``: ``idle_lead_in``, ``idle_lead_out``) are no problem and
  give no item, except a lead-out of ``LONG_LEAD_OUT_S`` (3 s) or more: one minor
  coaching line after the rest ("stop the recording when the arm is back at rest"),
  never a redo.
- Positive summary: when nothing is over a threshold (:func:`within_limits`: idle ends
  and near-threshold risks only), the first item has ``evidence == []``, severity
  ``minor``, subtask ``None`` and the whole episode as its window; it names the trim
  when there is one and says how many metrics came close to their limit. The near
  risks (worded as a margin: "smooth enough, but only just") and a long lead-out's line
  may follow. It is the only item allowed to cite nothing (``feedback_validation``).
- Numbers: a value and its threshold get up to two more decimals where they would
  read the same ("13.12 (limit 13.10)", not "13.1 (limit 13.1)").
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from dqaf_tui.analysis.evidence import joints_of, seconds_text
from dqaf_tui.analysis.metrics import texts_of
from dqaf_tui.report import Assessment, Evidence, FeedbackItem, FeedbackWhere
from dqaf_tui.task import Task

MAX_ITEMS = 5
LONG_LEAD_OUT_S = 3.0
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
class _Ctx:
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


def _saturation(c: _Ctx) -> tuple[str, str]:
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


def _ldlj(c: _Ctx) -> tuple[str, str]:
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


def _chatter(c: _Ctx) -> tuple[str, str]:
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


def _static(c: _Ctx) -> tuple[str, str]:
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


def _regression(c: _Ctx, to: str) -> tuple[str, str]:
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


def _stall(c: _Ctx) -> tuple[str, str]:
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


def _incomplete(c: _Ctx) -> tuple[str, str]:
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


def _unusable(c: _Ctx) -> tuple[str, str]:
    detail = c.e.detail[:1].upper() + c.e.detail[1:] if c.e.detail else "It is unusable"
    return (f"This take cannot be judged. {detail}.",
            "Redo the take: record it again from the start, and stop the recording only "
            "once the arm is back at rest.")


def _lead_out(c: _Ctx) -> tuple[str, str]:
    what = (f"After the task the arms held still for {_num(c.e.value)} s before the "
            "recording stopped.")
    return what, ("Stop the recording once the arm is back at rest; the idle end can be "
                  "trimmed for training.")


def _generic(c: _Ctx) -> tuple[str, str]:
    what = (f"{c.when}{c.during} {c.e.metric.replace('_', ' ')} was "
            f"{_num(c.e.value, 3)}{c.vs(_num(c.e.threshold, 3))}.")
    return what, "Compare this part of the episode with the expert demonstration."


_WRITERS: dict[str, Callable[[_Ctx], tuple[str, str]]] = {
    "action_saturation": _saturation, "ldlj": _ldlj, "gripper_chatter": _chatter,
    "static_fraction": _static, "stall": _stall, "incomplete": _incomplete,
    "idle_lead_out": _lead_out, "unusable_recording": _unusable,
}


def tier(e: Evidence) -> int:
    """Priority tier: 0 an unusable recording or an incomplete plan, 1 other semantic
    anomalies, 2 major exceedances, 3 minor exceedances, 4 near-threshold risks, 5 idle
    ends (``info``)."""
    if e.metric == "unusable_recording":
        return 0
    if e.status == "info":
        return 5
    if e.status == "near":
        return 4
    if e.kind == "semantic":
        return 0 if e.metric == "incomplete" else 1
    return 2 if e.severity == "major" else 3


def _closeness(e: Evidence) -> float:
    if e.value is None or e.threshold is None:
        return 0.0
    return -abs(e.threshold - e.value) / max(abs(e.threshold), 1e-9)


def within_limits(evidence: Sequence[Evidence]) -> bool:
    """Nothing over a threshold: every evidence item an idle end (``info``) or a
    near-threshold risk (``near``). Such a take gets the positive summary first."""
    return all(e.status in ("info", "near") for e in evidence)


class TemplateFeedback:
    """The deterministic feedback writer (module docstring)."""

    name = "template"

    def __init__(self, max_items: int = MAX_ITEMS) -> None:
        self.max_items = max_items

    def write(self, assessment: Assessment, task: Task) -> list[FeedbackItem]:
        used: set[str] = set()  # coaching sentences already quoted
        unusable = [e for e in assessment.evidence if e.metric == "unusable_recording"]
        if unusable:  # nothing else said of such a take means anything
            return [self.item(unusable, assessment, task, used)]
        groups = self.groups(assessment.evidence)
        coaching = [[e] for e in assessment.evidence if e.metric == "idle_lead_out"
                    and (e.value or 0.0) >= LONG_LEAD_OUT_S]
        near_ids = {e.id for e in assessment.evidence if e.status == "near"}
        if not within_limits(assessment.evidence):
            return [self.item(g, assessment, task, used)
                    for g in (groups + coaching)[:self.max_items]]
        items = [self.item(g, assessment, task, used)
                 for g in (groups + coaching)[:self.max_items - 1]]
        listed = sum(1 for it in items if set(it.evidence) & near_ids)
        return [self.summary(assessment, task, listed), *items]

    @staticmethod
    def groups(evidence: Sequence[Evidence]) -> list[list[Evidence]]:
        """Evidence grouped into items, in priority order (module docstring)."""
        firm = sorted((e for e in evidence if tier(e) < 4),
                      key=lambda e: (e.severity != "major", tier(e), e.t_start, e.metric))
        near: dict[str, Evidence] = {}
        for e in sorted((e for e in evidence if tier(e) == 4),
                        key=lambda e: (-_closeness(e), e.t_start)):
            near.setdefault(e.metric, e)
        return [[e] for e in firm] + [[e] for e in near.values()]

    def item(self, group: list[Evidence], a: Assessment, task: Task,
             used: set[str] | None = None) -> FeedbackItem:
        """The item for a group of evidence (the first one sets metric and step)."""
        e = group[0]
        plan = list(a.plan or task.plan)
        dur = max(a.episode.duration_s, 0.0)
        t0 = max(0.0, min(x.t_start for x in group))
        t1 = min(dur, max(x.t_end for x in group)) if dur > 0 else max(x.t_end for x in group)
        sub = e.subtask if e.subtask is not None and 1 <= e.subtask <= len(plan) else None
        step = step_text(plan[sub - 1]) if sub is not None else ""
        ctx = _Ctx(e=e, plan=plan, step=step, kind=action_of(step), near=e.status == "near",
                   obj=object_of(step, *plan, task.description),
                   when=f"Between {t0:.1f} s and {max(t0, t1):.1f} s",
                   during=f", during \"{step}\"," if step else ",",
                   cut=a.episode.status == "aborted")
        if e.metric in ("backtracking", "progress_drop"):
            what, change = _regression(ctx, _went_to(e, a, plan))
        else:
            what, change = _WRITERS.get(e.metric, _generic)(ctx)
        if ctx.near:
            change = "To keep a margin: " + change[:1].lower() + change[1:]
        tip = "" if ctx.cut and e.metric == "incomplete" else coaching_tip(  # no coaching
            task.coaching, e.metric, step, set() if used is None else used)  # for a cut file
        return FeedbackItem(
            what=what, change=f"{change} {tip}".strip(),
            where=FeedbackWhere(subtask=sub, t_start=round(t0, 3), t_end=round(max(t0, t1), 3)),
            evidence=[x.id for x in group], source="template",
            severity="major" if any(x.severity == "major" and x.status == "exceed"
                                    for x in group) else "minor")

    @staticmethod
    def summary(a: Assessment, task: Task, close: int = 0) -> FeedbackItem:
        """The positive summary (nothing over a threshold: idle ends and ``close``
        near-threshold risks at most)."""
        done = " and the plan was completed" if a.plan_completed else ""
        what = (f"No problems found: every metric stayed within its threshold{done} "
                f"({a.episode.duration_s:.1f} s, quality {a.quality.score:.1f} of 10).")
        if close == 1:
            what += " One came close to its limit: a margin to keep, below."
        elif close:
            what += f" {close} came close to their limits: margins to keep, below."
        trim = a.trim
        if trim is not None and (trim.cut_start_s > 0 or trim.cut_end_s > 0):
            what += (f" For training, {trim.cut_start_s:.1f} s of idle lead-in and "
                     f"{trim.cut_end_s:.1f} s of lead-out can be trimmed.")
        change = "Nothing to change: keep this pace and technique."
        if task.coaching.strip():
            change += " " + _sentences(task.coaching)[0]
        end = round(max(a.episode.duration_s, 0.0), 3)
        whole = FeedbackWhere(subtask=None, t_start=0.0, t_end=end)
        return FeedbackItem(what=what, change=change, evidence=[], severity="minor", where=whole)


def _went_to(e: Evidence, a: Assessment, plan: list[str]) -> str:
    """The plan step a regression went back to (lowest subtask in its window)."""
    rows = [u.subtask for u in a.semantic_trace if e.t_start - 1e-6 <= u.t <= e.t_end + 1e-6]
    m = re.search(r"to step (\d+)", e.detail)
    low = min(rows) if rows else (int(m.group(1)) if m else None)
    if low is None or not 1 <= low <= len(plan) or (e.subtask is not None and low >= e.subtask):
        return ""
    return step_text(plan[low - 1])


def _sentences(text: str) -> list[str]:
    return [s.strip() for s in re.split(r"(?<=[.!?])\s+", text.strip()) if s.strip()]


def coaching_tip(coaching: str, metric: str, step: str, used: set[str]) -> str:
    """The unused coaching sentence with most of the metric's keywords (a keyword is a
    word or a phrase of whole words: ``MetricTexts``; a phrase, being more specific,
    counts its words), ties broken by words of the step ("" when none has a keyword);
    marks it used."""
    keys = texts_of(metric).keywords
    steps = {w for w in re.findall(r"[a-z]+", step.lower()) if len(w) > 3}
    best, score = "", (0, 0)
    for s in _sentences(coaching):
        words = re.findall(r"[a-z]+", s.lower().replace("n't", " not"))  # don't: do not
        text = f" {' '.join(words)} "
        n = (sum(k.count(" ") + 1 for k in keys if f" {k} " in text),
             len(steps & set(words)))
        if s not in used and n[0] > 0 and n > score:
            best, score = s, n
    if best:
        used.add(best)
    return best
