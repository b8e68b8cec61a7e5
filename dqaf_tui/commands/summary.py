"""The human-readable summary table of ``analyze`` (rich); verdicts read as on the
station's screens (``verdict_style``: "cannot judge: redo", "pass, 2 to fix").

Under the table, a warning for every task file whose ``[reference]`` episodes cannot
be read (:func:`reference_problems`; paths in a task file are relative to it, so a
task file copied elsewhere loses them): its episodes were assessed without a progress
trace and their scores use telemetry alone, which the table alone would not show.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from dqaf_tui.report import Assessment, ReadFailure
from dqaf_tui.verdict_style import verdict_label
from dqaf_tui.widgets.score_style import score_style

SEVERITY_ORDER = {"major": 0, "minor": 1}


def worst_evidence(a: Assessment) -> str:
    """The worst item (exceed before near, major before minor, then earliest); idle
    ends (``info``) are no problem and never the worst. A take that cannot be judged
    shows its ``unusable_recording`` item, with why: nothing else in it means anything."""
    for e in a.evidence:
        if e.metric == "unusable_recording":
            return f"{e.id} cannot be judged: {e.detail.split(';')[0]}"
    judged = [e for e in a.evidence if e.status != "info"]
    if not judged:
        return ""
    e = min(judged, key=lambda x: (x.status != "exceed", SEVERITY_ORDER[x.severity],
                                   x.t_start))
    return f"{e.id} {e.metric} {e.status} {e.t_start:.1f}-{e.t_end:.1f}s"


def reference_problems(task_file: Path) -> list[str]:
    """``<path> (<why>)`` for each reference episode named by ``task_file`` that cannot
    be found (the readers' own check, without reading the recording); a task file that
    does not load is not this function's to report (the commands refuse it)."""
    from dqaf_tui.errors import DqafError
    from dqaf_tui.sources.detect import discover_one
    from dqaf_tui.task import load_task

    try:
        task = load_task(task_file)
    except (DqafError, OSError, ValueError):
        return []
    if task.reference is None:
        return []
    out = []
    for p in task.reference.all_episodes:
        try:
            discover_one(p, robot_hint=task.robot)
        except DqafError as e:
            why = str(e).removeprefix(f"{p}: ")
            out.append(f"{p} ({why})")
    return out


def reference_warnings(results: Sequence[Assessment | ReadFailure]) -> list[str]:
    """One warning per task file whose references cannot be read, counting its
    episodes assessed without a progress trace."""
    by_task: dict[str, int] = {}
    for r in results:
        if isinstance(r, Assessment) and r.provenance.task_source.startswith("file:"):
            task_file = r.provenance.task_source.removeprefix("file:")
            by_task[task_file] = by_task.get(task_file, 0) + (not r.semantic_trace)
    out = []
    for task_file, untraced in by_task.items():
        missing = reference_problems(Path(task_file))
        if missing and untraced:
            out.append(f"warning: {untraced} episode(s) have no progress trace: the "
                       f"references of {task_file} cannot be read: {'; '.join(missing)}. "
                       "Their scores use telemetry alone. Paths in [reference] are "
                       "relative to the task file: keep a copied task file beside the "
                       "recordings, or give absolute paths.")
    return out


def print_summary(results: Sequence[Assessment | ReadFailure]) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(title="dqaf-tui assessment", header_style="bold")
    for col in ("episode", "duration", "score", "verdict", "major", "minor", "worst evidence"):
        table.add_column(col, justify="right" if col in ("duration", "score", "major", "minor")
                         else "left", no_wrap=col in ("episode", "verdict"))
    for r in results:
        if isinstance(r, ReadFailure):
            table.add_row(r.episode["id"], "", "", "[red]error[/]", "", "", r.error[:80])
            continue
        q = r.quality.score
        label = verdict_label(r.verdict, r.errors.major, r.verdict_basis)
        verdict = "" if label is None else f"[{label.style}]{label.short}[/]"
        table.add_row(r.episode.id, f"{r.episode.duration_s:.1f}s", f"[{score_style(q)}]{q:.1f}[/]",
                      verdict, str(r.errors.major), str(r.errors.minor), worst_evidence(r))
    console = Console()
    console.print(table)
    for line in reference_warnings(results):
        console.print(line, style="yellow", highlight=False, markup=False, soft_wrap=True)
