"""The human-readable summary table of ``analyze`` (rich); verdicts read as on the
station's screens (``widgets.verdict_style``: "cannot judge: redo", "pass, 2 to fix")."""

from __future__ import annotations

from collections.abc import Sequence

from dqaf_tui.report import Assessment, ReadFailure
from dqaf_tui.widgets.score_style import score_style
from dqaf_tui.widgets.verdict_style import verdict_label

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
    Console().print(table)
