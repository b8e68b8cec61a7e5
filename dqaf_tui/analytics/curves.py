"""Learning curves: per operator, score, major errors and completion time per episode.

One series per operator x task x condition (the groups of the table), its episodes in
time order (:mod:`.records`) numbered 1..n. Each series carries the raw values and their
**5-episode rolling average**: trailing window, ``min_periods = 1``, i.e.

    rolling[i] = mean(x[max(0, i - 4)] .. x[i])       (0-based i)

so the first four points average the 1..4 episodes seen so far. Missing values (an
episode without a duration) are skipped by the window, and the average is None when
its window holds none.

Plots: one figure per operator with three panels (quality score, major errors,
completion time vs episode number); faint lines are the episodes, bold lines the
rolling averages; feedback series in greens, no-feedback in reds, unknown in blues.
Written as PNG and SVG with matplotlib's Agg renderer (imported only when plotting;
no global pyplot state). Files carry no creation date, so reruns give equal SVGs.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from dqaf_tui.analytics.records import EpisodeRecord, assessed
from dqaf_tui.analytics.table import group_key, group_order

WINDOW = 5
METRICS = ("score", "major", "duration_s")
LABELS = {"score": "quality score", "major": "major errors", "duration_s": "completion time (s)"}
FIG_SIZE = (12.0, 3.6)  # inches
DPI = 100               # so a PNG is 1200 x 360 pixels
PALETTES = {"feedback": ("#1b7837", "#5aae61", "#a6dba0", "#00441b"),
            "no_feedback": ("#b2182b", "#ef8a62", "#d6604d", "#67001f"),
            "unknown": ("#2166ac", "#67a9cf", "#4393c3", "#053061")}


def rolling_mean(values: Sequence[float | None], window: int = WINDOW) -> list[float | None]:
    """Trailing rolling mean with ``min_periods = 1`` (see the module docstring)."""
    out: list[float | None] = []
    for i in range(len(values)):
        win = [v for v in values[max(0, i - window + 1): i + 1] if v is not None]
        out.append(math.fsum(win) / len(win) if win else None)
    return out


@dataclass(frozen=True)
class Series:
    """One learning curve: an operator's episodes of one task in one condition."""

    operator: str
    task: str
    condition: str
    keys: tuple[str, ...]
    values: dict[str, list[float | None]]

    @property
    def label(self) -> str:
        return f"{self.task} ({self.condition.replace('_', ' ')})"

    @property
    def episode_numbers(self) -> list[int]:
        return list(range(1, len(self.keys) + 1))

    def rolling(self, metric: str) -> list[float | None]:
        return rolling_mean(self.values[metric])

    def as_dict(self) -> dict[str, Any]:
        return {"operator": self.operator, "task": self.task, "condition": self.condition,
                "window": WINDOW, "episode": self.episode_numbers, "keys": list(self.keys),
                **{m: self.values[m] for m in METRICS},
                **{f"{m}_rolling": self.rolling(m) for m in METRICS}}


def _value(r: EpisodeRecord, metric: str) -> float | None:
    v = getattr(r, metric)
    return None if v is None else float(v)


def build_curves(records: Sequence[EpisodeRecord], include_experts: bool = False,
                 ) -> list[Series]:
    """The learning curves of the assessed ``records`` (given in time order)."""
    groups: dict[tuple[str, str, str], list[EpisodeRecord]] = {}
    for r in assessed(records, include_experts):
        groups.setdefault(group_key(r), []).append(r)
    return [Series(k[0], k[1], k[2], tuple(r.key for r in groups[k]),
                   {m: [_value(r, m) for r in groups[k]] for m in METRICS})
            for k in sorted(groups, key=group_order)]


def by_operator(curves: Sequence[Series]) -> dict[str, list[Series]]:
    out: dict[str, list[Series]] = {}
    for s in curves:
        out.setdefault(s.operator, []).append(s)
    return out


def safe_name(name: str) -> str:
    """``name`` usable as a file name on every system."""
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "operator"


def _points(xs: list[int], ys: list[float | None]) -> tuple[list[int], list[float]]:
    pairs = [(x, y) for x, y in zip(xs, ys, strict=True) if y is not None]
    return [p[0] for p in pairs], [p[1] for p in pairs]


def figure(operator: str, series: Sequence[Series]) -> Any:
    """The matplotlib Figure of one operator's curves (three panels)."""
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    fig = Figure(figsize=FIG_SIZE, dpi=DPI, layout="constrained")
    axes = fig.subplots(1, len(METRICS))
    used: dict[str, int] = {}
    colours = []
    for s in series:
        palette = PALETTES.get(s.condition, PALETTES["unknown"])
        colours.append(palette[used.get(s.condition, 0) % len(palette)])
        used[s.condition] = used.get(s.condition, 0) + 1
    for ax, metric in zip(axes, METRICS, strict=True):
        for s, colour in zip(series, colours, strict=True):
            xs, ys = _points(s.episode_numbers, s.values[metric])
            ax.plot(xs, ys, color=colour, alpha=0.3, linewidth=1.0, marker="o", markersize=2.5)
            xs, ys = _points(s.episode_numbers, s.rolling(metric))
            ax.plot(xs, ys, color=colour, linewidth=2.4, label=s.label,
                    marker="o" if len(xs) == 1 else None, markersize=5)
        ax.set_title(LABELS[metric], fontsize=10)
        ax.set_xlabel("episode")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.grid(True, alpha=0.3)
        if metric == "score":
            ax.set_ylim(0, 10.2)
        elif metric == "major":
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_ylim(bottom=-0.15)
    axes[0].legend(fontsize=8, loc="lower right")
    fig.suptitle(f"operator {operator}: episodes (faint) and {WINDOW}-episode rolling "
                 "averages (bold)", fontsize=11)
    return fig


def write_plots(curves: Sequence[Series], out_dir: Path,
                formats: Sequence[str] = ("png", "svg")) -> list[Path]:
    """Write one figure per operator as ``learning_<operator>.<fmt>``; returns the paths."""
    import matplotlib

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []
    names: set[str] = set()
    for operator, series in by_operator(curves).items():
        name = f"learning_{safe_name(operator)}"
        while name in names:
            name += "_"
        names.add(name)
        fig = figure(operator, series)
        with matplotlib.rc_context({"svg.hashsalt": "dqaf", "svg.fonttype": "path"}):
            for fmt in formats:
                path = out_dir / f"{name}.{fmt}"
                metadata: dict[str, Any] = {"Date": None} if fmt == "svg" else {}
                fig.savefig(path, format=fmt, dpi=DPI, metadata=metadata)
                written.append(path)
    return written
