"""``dqaf-tui report DIR``: study analytics per operator, task and feedback condition.

Uses the assessments in DIR's store (``DIR/.dqaf`` or ``--state-dir``) and assesses
whatever is missing or outdated first (in forked workers, or as Ray tasks with
``--executor ray [--ray-address ADDR]``: ``dqaf_tui.batch``; this process stores them).
Prints the paper's Table I per operator x task x condition (completion time, quality
score, major errors as mean ± SEM; success rate; number of episodes) and the learning
curves per operator (score, major errors, completion time by episode, with 5-episode
trailing rolling averages) as sparkline rows.

- ``--json``: the whole table and the curves as one JSON object on stdout.
- ``--plots OUT_DIR``: also writes one PNG and one SVG per operator (three panels).
- ``--include-experts``: count episodes under an ``experts/`` folder too.

Definitions (``dqaf_tui.analytics``): SEM = sample std (ddof=1) / sqrt(n), undefined
(null) for n = 1; success = stored verdict ``pass`` (major errors <= 3 and, with a
semantic trace, the plan completed); condition = ``feedback_shown`` of the episode's
current decision (``unknown`` when undecided); operator ``unknown`` when none recorded.
"""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dqaf_tui.analytics.collect import Collected
from dqaf_tui.analytics.curves import LABELS, METRICS, WINDOW, Series, by_operator
from dqaf_tui.analytics.records import is_expert
from dqaf_tui.analytics.table import GroupRow
from dqaf_tui.commands.collect import add_store_options, collect_records, task_file_of
from dqaf_tui.commands.common import add_executor_option
from dqaf_tui.commands.state_log import logged

BARS = "▁▂▃▄▅▆▇█"
DEFINITIONS = {
    "completion_time_s": "episode duration (episode.duration_s), seconds",
    "sem": "sample standard deviation (ddof=1) / sqrt(n); null for n=1 (undefined)",
    "success_rate_pct": "100 * episodes with stored verdict 'pass' / n; the verdict is "
                        "pass when major errors <= 3 and, with a semantic trace, the plan "
                        "was completed",
    "condition": "feedback_shown of the episode's current decision: feedback | "
                 "no_feedback | unknown (no decision)",
    "rolling": f"trailing {WINDOW}-episode mean, min_periods=1, episodes in time order "
               "(first seen by the store, then key)",
}


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("report", help="study analytics per operator and task",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, metavar="DIR", help="recordings folder")
    p.add_argument("--json", action="store_true", help="print the table and curves as JSON")
    p.add_argument("--plots", type=Path, metavar="OUT_DIR",
                   help="write learning-curve figures (PNG and SVG, one per operator) here")
    p.add_argument("--include-experts", action="store_true",
                   help="count episodes under experts/ folders too")
    add_store_options(p)
    add_executor_option(p)
    p.set_defaults(run=run)


def gather(args: argparse.Namespace, include_experts: bool,
           ) -> tuple[Collected, list[GroupRow], list[Series]]:
    """Collect DIR's assessments and build (collected, table rows, curves)."""
    from dqaf_tui.analytics.curves import build_curves
    from dqaf_tui.analytics.table import build_table

    collected, records = collect_records(args, task_file_of(args))
    return collected, build_table(records, include_experts), build_curves(records,
                                                                          include_experts)


@logged
def run(args: argparse.Namespace) -> int:
    collected, table, curves = gather(args, args.include_experts)
    plots = []
    if args.plots is not None:
        from dqaf_tui.analytics.curves import write_plots

        plots = write_plots(curves, args.plots)
    n_experts = sum(1 for k in collected.keys if is_expert(k))
    if args.json:
        doc: dict[str, Any] = {
            "dir": str(args.dir), "include_experts": args.include_experts,
            "definitions": DEFINITIONS, "table": [row.as_dict() for row in table],
            "curves": [s.as_dict() for s in curves], "plots": [str(p) for p in plots],
            "episodes": len(collected.keys), "assessed_now": len(collected.assessed),
            "failures": [{"key": k, "error": m} for k, m in collected.failures]}
        print(json.dumps(doc, ensure_ascii=False, indent=2))
    else:
        print_report(table, curves, plots, n_experts if not args.include_experts else 0)
    return 1 if collected.failures else 0


def sparkline(values: Sequence[float | None], lo: float, hi: float) -> str:
    """One bar character per value scaled into [lo, hi]; a blank for None."""
    out = []
    for v in values:
        if v is None:
            out.append(" ")
            continue
        frac = 0.0 if hi <= lo else (min(max(v, lo), hi) - lo) / (hi - lo)
        out.append(BARS[min(len(BARS) - 1, int(frac * len(BARS)))])
    return "".join(out)


def _scale(metric: str, values: list[float]) -> tuple[float, float]:
    if metric == "score":
        return 0.0, 10.0
    if metric == "major":
        return 0.0, max(values, default=1.0) or 1.0
    return min(values, default=0.0), max(values, default=1.0)


def _fmt(v: float | None) -> str:
    return "-" if v is None else f"{v:.2f}"


def print_report(table: Sequence[GroupRow], curves: Sequence[Series], plots: Sequence[Path],
                 n_experts_left_out: int) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    if not console.is_terminal:  # a pipe or a file: no need to fit 80 columns
        console = Console(width=120)
    t = Table(title="Study summary: mean ± SEM per operator x task x condition",
              header_style="bold")
    for col in ("operator", "task", "condition", "n", "time (s)", "score", "major err.",
                "success"):
        t.add_column(col, justify="left" if col in ("operator", "task", "condition")
                     else "right", no_wrap=col not in ("operator", "task"))
    for row in table:
        rate = row.success_rate
        t.add_row(row.operator, row.task, row.condition.replace("_", " "), str(row.n),
                  row.completion_time.text(1), row.score.text(2), row.major.text(2),
                  "-" if rate is None else f"{rate:.1f} % ({row.n_pass}/{row.n})")
    console.print(t)
    console.print("time = episode duration; SEM = sample std (ddof=1) / √n, undefined for "
                  "n = 1 (no SEM); success = share of verdict pass (major errors ≤ 3, plan "
                  "completed); condition = feedback_shown of the current decision.",
                  style="dim", highlight=False)
    if n_experts_left_out:
        console.print(f"{n_experts_left_out} expert episodes left out (--include-experts "
                      "counts them).", style="dim", highlight=False)
    for operator, series in by_operator(curves).items():
        c = Table(title=f"Learning curves: operator {operator} ({WINDOW}-episode rolling "
                        "average, trailing)", header_style="bold")
        for col in ("task (condition)", "metric", "episodes", "rolling", "first → last"):
            c.add_column(col)
        for s in series:
            for metric in METRICS:
                raw = s.values[metric]
                roll = s.rolling(metric)
                lo, hi = _scale(metric, [v for v in raw if v is not None])
                known = [v for v in roll if v is not None]
                c.add_row(s.label, LABELS[metric], sparkline(raw, lo, hi),
                          sparkline(roll, lo, hi),
                          f"{_fmt(known[0] if known else None)} → "
                          f"{_fmt(known[-1] if known else None)}")
        console.print(c)
    for p in plots:
        console.print(f"wrote {p}", highlight=False)
