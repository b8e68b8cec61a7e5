"""``dqaf-tui validate DIR --labels LABELS.csv``: agreement with expert labels.

Uses the assessments in DIR's store (``DIR/.dqaf`` or ``--state-dir``), assessing
whatever is missing or outdated first (in forked workers, or as Ray tasks with
``--executor ray [--ray-address ADDR]``: ``dqaf_tui.batch``), and compares them with the labels
(``episode,label[,cause,t_start,t_end]``, episode = folder relative to the labels
file's folder, label ``good``/``bad``, one row per cause).

An episode is flagged (predicted bad) by its stored verdict ``fail`` (``--flag
verdict``, the default and the paper's flagging) or by any major error (``--flag
major``); both criteria are always computed. Prints the confusion matrix of the chosen
criterion, recall = TP / (TP + FN) (failure detection), precision = TP / (TP + FP) and
accuracy for both, the paper's figures as a reference, and where causes are labelled
the cause agreement (a major evidence item of the cause's metric overlaps its window)
and the window IoU. ``--json`` prints all of it as one JSON object.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from dqaf_tui.analytics.validation import FLAGS
from dqaf_tui.commands.collect import add_store_options, collect_records, task_file_of
from dqaf_tui.commands.common import add_executor_option
from dqaf_tui.commands.state_log import logged
from dqaf_tui.errors import DqafError


def add_parser(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("validate", help="agreement of the assessments with expert labels",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("dir", type=Path, metavar="DIR", help="recordings folder")
    p.add_argument("--labels", type=Path, required=True, metavar="LABELS.csv",
                   help="labels: episode,label[,cause,t_start,t_end]")
    p.add_argument("--flag", choices=FLAGS, default="verdict",
                   help="what flags an episode as bad: verdict fail (default) or any major error")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    add_store_options(p)
    add_executor_option(p)
    p.set_defaults(run=run)


@logged
def run(args: argparse.Namespace) -> int:
    from dqaf_tui.analytics.validation import match_records, read_labels, validate

    labels = read_labels(args.labels)
    collected, records = collect_records(args, task_file_of(args))
    matched = match_records(labels, args.labels.parent, records)
    if not matched:
        raise DqafError(f"none of the {len(labels)} labelled episodes of {args.labels} has "
                        f"an assessment under {args.dir}")
    result = validate(labels, matched, args.flag)
    result = {"dir": str(args.dir), "labels": str(args.labels), **result,
              "failures": [{"key": k, "error": m} for k, m in collected.failures]}
    if args.json:
        print(json.dumps(result, ensure_ascii=False, indent=2))
    else:
        print_result(result)
    return 1 if collected.failures else 0


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{v:.1f} %"


def print_result(res: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    if not console.is_terminal:  # a pipe or a file: no need to fit 80 columns
        console = Console(width=120)
    flag = res["flag"]
    p = res["primary"]
    console.print(f"[bold]Confusion matrix[/] (flag: {_flag_text(flag)}; {res['n_matched']} "
                  f"of {res['n_labelled']} labelled episodes assessed)", highlight=False)
    m = Table(header_style="bold")
    for col in ("", "flagged bad", "not flagged"):
        m.add_column(col, justify="right" if col else "left")
    m.add_row("labelled bad", f"TP {p['tp']}", f"FN {p['fn']}")
    m.add_row("labelled good", f"FP {p['fp']}", f"TN {p['tn']}")
    console.print(m)

    t = Table(title="Failure detection (* = primary flag)", header_style="bold")
    for col in ("criterion", "TP", "FP", "FN", "TN", "recall", "precision", "accuracy"):
        t.add_column(col, justify="left" if col == "criterion" else "right")
    for name in sorted(res["criteria"], key=lambda f: f != flag):
        c = res["criteria"][name]
        t.add_row(f"ours: {_flag_text(name)}" + (" *" if name == flag else ""),
                  *(str(c[k]) for k in ("tp", "fp", "fn", "tn")),
                  _pct(c["recall_pct"]), _pct(c["precision_pct"]), _pct(c["accuracy_pct"]))
    pp = res["paper"]
    t.add_row("paper (100 episodes)", *(str(pp[k]) for k in ("tp", "fp", "fn", "tn")),
              _pct(pp["recall_pct"]), _pct(pp["precision_pct"]), _pct(pp["accuracy_pct"]),
              style="dim")
    console.print(t)
    console.print(f"reference: paper recall {pp['recall_pct']:.1f} % ({pp['tp']}/"
                  f"{pp['tp'] + pp['fn']}), precision {pp['precision_pct']:.1f} % "
                  f"({pp['tp']}/{pp['tp'] + pp['fp']}); ours ({_flag_text(flag)}): recall "
                  f"{_pct(p['recall_pct'])}, precision {_pct(p['precision_pct'])}",
                  highlight=False)
    if res["missing"]:
        console.print(f"[yellow]not found or not assessed under {res['dir']}:[/] "
                      + ", ".join(res["missing"]), highlight=False)
    _print_causes(console, res["causes"])


def _flag_text(flag: str) -> str:
    return "verdict fail" if flag == "verdict" else "any major error"


def _print_causes(console: Any, causes: dict[str, Any]) -> None:
    from rich.table import Table

    if not causes["n"]:
        return
    console.print("[bold]Cause agreement[/] (found = a major evidence item of the cause's "
                  "metric overlaps the labelled window)", highlight=False)
    t = Table(header_style="bold")
    for col in ("episode", "cause", "window (s)", "found", "evidence", "IoU"):
        t.add_column(col, justify="right" if col == "IoU" else "left",
                     no_wrap=col in ("episode", "window (s)"))
    for c in causes["items"]:
        window = "-" if c["t_start"] is None else f"{c['t_start']:.2f}-{c['t_end']:.2f}"
        found = "[green]yes[/]" if c["found"] else "[red]no[/]" if c["metrics"] \
            else "[yellow]unmapped[/]"
        t.add_row(c["episode"], c["cause"], window, found, ", ".join(c["evidence"]),
                  "-" if c["iou"] is None else f"{c['iou']:.2f}")
    console.print(t)
    iou = causes["mean_iou_found"]
    console.print(f"causes found {causes['found']}/{causes['n']} "
                  f"({_pct(causes['agreement_pct'])}); mean window IoU over found causes "
                  f"{'-' if iou is None else f'{iou:.2f}'}", highlight=False)
