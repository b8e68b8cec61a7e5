"""Agreement of the assessments with labelled episodes (paper, "Framework Validation").

Labels: a CSV with columns ``episode`` (the episode folder relative to the labels
file's folder, e.g. ``episode_0003``), ``label`` (``good`` or ``bad``) and optionally
``cause``, ``t_start``, ``t_end`` (seconds), one row per cause.

Flags (a *positive* is an episode predicted bad), two criteria, both reported:

- ``verdict`` (primary, the paper's flagging): the stored verdict is ``fail``;
- ``major``: the episode has at least one major error.

With ``TP`` = bad and flagged, ``FP`` = good and flagged, ``FN`` = bad and not flagged,
``TN`` = good and not flagged:

- recall (failure detection) = TP / (TP + FN), over the bad episodes;
- precision = TP / (TP + FP), over the flagged episodes;
- accuracy = (TP + TN) / (TP + FP + FN + TN);

each None when its denominator is 0. The paper's figures (100 episodes, 72 good,
28 bad; 26 flagged, 24 of them bad) are kept in :data:`PAPER` for comparison.

Cause agreement: a labelled cause counts as **found** when a MAJOR evidence item of a
matching metric (:data:`CAUSE_METRICS`) overlaps its window (a positive-length overlap;
a zero-length window must lie inside the item); a cause without a window is found by
any such item. Its **window IoU** is ``|W ∩ U| / |W ∪ U|`` for the labelled window W and
the union U of the matching major items that overlap it (0 when not found). The summary
gives the share of causes found and the mean IoU over the found causes.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dqaf_tui.analytics.records import EpisodeRecord
from dqaf_tui.errors import UsageError

CAUSE_METRICS: dict[str, tuple[str, ...]] = {
    "jerk": ("ldlj",), "chatter": ("gripper_chatter",),
    "stall": ("static_fraction", "stall"), "saturation": ("action_saturation",),
    "backtrack": ("backtracking", "progress_drop"), "incomplete": ("incomplete",)}
FLAGS = ("verdict", "major")
LABELS = ("good", "bad")


def flagged(record: EpisodeRecord, flag: str) -> bool:
    """Is the episode predicted bad under criterion ``flag`` (see the docstring)?"""
    if flag == "verdict":
        return record.verdict == "fail"
    if flag == "major":
        return (record.major or 0) >= 1
    raise ValueError(f"unknown flag {flag!r}")


def _ratio(num: int, den: int) -> float | None:
    return 100.0 * num / den if den else None


@dataclass(frozen=True)
class Confusion:
    """Counts of one criterion; positive = bad."""

    tp: int
    fp: int
    fn: int
    tn: int

    @property
    def recall(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fn)

    @property
    def precision(self) -> float | None:
        return _ratio(self.tp, self.tp + self.fp)

    @property
    def accuracy(self) -> float | None:
        return _ratio(self.tp + self.tn, self.tp + self.fp + self.fn + self.tn)

    def as_dict(self) -> dict[str, Any]:
        return {"tp": self.tp, "fp": self.fp, "fn": self.fn, "tn": self.tn,
                "recall_pct": self.recall, "precision_pct": self.precision,
                "accuracy_pct": self.accuracy}


def confusion(pairs: Sequence[tuple[str, bool]]) -> Confusion:
    """The confusion matrix of ``(label, flagged)`` pairs, label ``good`` or ``bad``."""
    tp = sum(1 for lab, f in pairs if lab == "bad" and f)
    fp = sum(1 for lab, f in pairs if lab == "good" and f)
    fn = sum(1 for lab, f in pairs if lab == "bad" and not f)
    tn = sum(1 for lab, f in pairs if lab == "good" and not f)
    return Confusion(tp, fp, fn, tn)


PAPER = Confusion(tp=24, fp=2, fn=4, tn=70)  # 72 good, 28 bad; recall 85.7 %, precision 92.3 %


@dataclass(frozen=True)
class Cause:
    kind: str
    t_start: float | None
    t_end: float | None


@dataclass
class Label:
    episode: str
    label: str
    causes: list[Cause] = field(default_factory=list)


def _time(text: str | None, where: str) -> float | None:
    text = (text or "").strip()
    if not text:
        return None
    try:
        value = float(text)
    except ValueError:
        raise UsageError(f"{where}: {text!r} is not a time in seconds") from None
    if not math.isfinite(value):
        raise UsageError(f"{where}: {text!r} is not a time in seconds")
    return value


def read_labels(path: Path) -> list[Label]:
    """The labelled episodes of a labels CSV, in file order (see the docstring)."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = list(csv.DictReader(f))
            columns = set(rows[0]) if rows else set()
    except OSError as e:
        raise UsageError(f"--labels {path}: cannot be read ({e.strerror or e})") from None
    if not rows or not {"episode", "label"} <= columns:
        raise UsageError(f"--labels {path}: needs the columns 'episode' and 'label'")
    labels: dict[str, Label] = {}
    for n, row in enumerate(rows, start=2):
        where = f"{path}, line {n}"
        name = (row.get("episode") or "").strip()
        label = (row.get("label") or "").strip().lower()
        if not name or label not in LABELS:
            raise UsageError(f"{where}: needs an episode and a label 'good' or 'bad'")
        entry = labels.setdefault(name, Label(name, label))
        if entry.label != label:
            raise UsageError(f"{where}: {name} is labelled both {entry.label} and {label}")
        kind = (row.get("cause") or "").strip().lower()
        if kind:
            t0, t1 = _time(row.get("t_start"), where), _time(row.get("t_end"), where)
            if t0 is not None and t1 is not None and t1 < t0:
                t0, t1 = t1, t0
            entry.causes.append(Cause(kind, t0, t1))
    return list(labels.values())


def match_records(labels: Sequence[Label], labels_dir: Path,
                  records: Sequence[EpisodeRecord]) -> dict[str, EpisodeRecord]:
    """The assessed record of each labelled episode that has one: the episode at
    ``labels_dir / episode``, else the only record with that episode id in that folder
    (a LeRobot dataset's episode, an ``.mcap`` file named without its suffix)."""
    by_path = {Path(r.path).resolve(): r for r in records if r.assessment is not None}
    out: dict[str, EpisodeRecord] = {}
    for lab in labels:
        target = (labels_dir / lab.episode).resolve()
        rec = by_path.get(target)
        if rec is None:
            name, parent = target.name, target.parent
            hits = [r for p, r in by_path.items() if p.stem == name and p.parent == parent]
            hits += [r for p, r in by_path.items() if p == parent
                     and str(r.report.get("episode", {}).get("id")) == name]
            rec = hits[0] if len(hits) == 1 else None
        if rec is not None:
            out[lab.episode] = rec
    return out


def _merge(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    merged: list[tuple[float, float]] = []
    for a, b in sorted(intervals):
        if merged and a <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], b))
        else:
            merged.append((a, b))
    return merged


def window_iou(window: tuple[float, float], intervals: list[tuple[float, float]]) -> float:
    """``|W ∩ U| / |W ∪ U|`` of window W and the union U of ``intervals``."""
    a, b = window
    union = _merge(intervals)
    inter = sum(max(0.0, min(b, y) - max(a, x)) for x, y in union)
    total = (b - a) + sum(y - x for x, y in union) - inter
    return inter / total if total > 0 else 0.0


def _overlaps(cause: Cause, t0: float, t1: float) -> bool:
    if cause.t_start is None or cause.t_end is None:
        return True
    if cause.t_end == cause.t_start:
        return t0 <= cause.t_start <= t1
    return t0 < cause.t_end and t1 > cause.t_start


def cause_result(cause: Cause, evidence: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Whether the evidence found one labelled cause, and the window IoU."""
    metrics = CAUSE_METRICS.get(cause.kind, ())
    hits = []
    for e in evidence:
        t0, t1 = e.get("t_start"), e.get("t_end")
        if (e.get("severity") == "major" and e.get("metric") in metrics
                and isinstance(t0, int | float) and isinstance(t1, int | float)
                and _overlaps(cause, float(t0), float(t1))):
            hits.append(e)
    iou = None
    if cause.t_start is not None and cause.t_end is not None:
        iou = window_iou((cause.t_start, cause.t_end),
                         [(float(e["t_start"]), float(e["t_end"])) for e in hits])
    return {"cause": cause.kind, "t_start": cause.t_start, "t_end": cause.t_end,
            "metrics": list(metrics), "found": bool(hits), "iou": iou,
            "evidence": [str(e.get("id")) for e in hits]}


def validate(labels: Sequence[Label], matched: dict[str, EpisodeRecord],
             flag: str = "verdict") -> dict[str, Any]:
    """The whole validation result as a JSON-ready dict (see the module docstring)."""
    episodes: list[dict[str, Any]] = []
    causes: list[dict[str, Any]] = []
    for lab in labels:
        rec = matched.get(lab.episode)
        if rec is None:
            continue
        episodes.append({"episode": lab.episode, "key": rec.key, "label": lab.label,
                         "verdict": rec.verdict, "major": rec.major, "score": rec.score,
                         **{f"flagged_{f}": flagged(rec, f) for f in FLAGS}})
        causes += [{"episode": lab.episode, **cause_result(c, rec.evidence)}
                   for c in lab.causes]
    criteria = {f: confusion([(e["label"], e[f"flagged_{f}"]) for e in episodes]).as_dict()
                for f in FLAGS}
    by_kind: dict[str, dict[str, int]] = {}
    for c in causes:
        entry = by_kind.setdefault(c["cause"], {"n": 0, "found": 0})
        entry["n"] += 1
        entry["found"] += int(c["found"])
    found_ious = [c["iou"] for c in causes if c["found"] and c["iou"] is not None]
    n_found = sum(1 for c in causes if c["found"])
    return {
        "flag": flag, "primary": criteria[flag], "criteria": criteria,
        "n_labelled": len(labels), "n_matched": len(episodes),
        "missing": [lab.episode for lab in labels if lab.episode not in matched],
        "episodes": episodes,
        "causes": {"n": len(causes), "found": n_found, "agreement_pct": _ratio(n_found,
                   len(causes)), "mean_iou_found": math.fsum(found_ious) / len(found_ious)
                   if found_ious else None, "by_cause": dict(sorted(by_kind.items())),
                   "items": causes},
        "paper": {"n": 100, "good": 72, "bad": 28, **PAPER.as_dict()}}
