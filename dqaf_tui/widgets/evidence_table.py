"""The evidence table: one row per evidence item, worst first; the cursor selects one.

The status reads ``exceed major`` for a major item, ``exceed`` or ``near`` otherwise.

Moving the cursor posts :class:`EvidenceTable.Selected` with the item, so the screen can
show its detail and tint its time window on the trace.
"""

from __future__ import annotations

from dataclasses import dataclass

from rich.text import Text
from textual.message import Message
from textual.widgets import DataTable

from dqaf_tui.report import Assessment, Evidence
from dqaf_tui.widgets.metric_rows import SHORT_NAMES
from dqaf_tui.widgets.timeline import STATUS_STYLES

MAX_ROWS = 8
_ORDER = {"exceed": 0, "near": 1, "ok": 2}
_SEVERITY = {"major": 0, "minor": 1}


def _value(e: Evidence) -> str:
    if e.value is None:
        return ""
    if e.threshold is None:
        return f"{e.value:.3g}"
    return f"{e.value:.3g} > {e.threshold:.3g}" if e.value > e.threshold \
        else f"{e.value:.3g} ≤ {e.threshold:.3g}"


def ordered(evidence: list[Evidence]) -> list[Evidence]:
    """Exceeded before near, major before minor, then by time."""
    return sorted(evidence, key=lambda e: (_ORDER[e.status], _SEVERITY[e.severity],
                                           e.t_start, e.id))


class EvidenceTable(DataTable[Text | str]):
    """Evidence of one assessment (see module docstring)."""

    @dataclass
    class Selected(Message):
        evidence: Evidence | None

    def __init__(self, *, id: str | None = None, classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes, cursor_type="row", zebra_stripes=True)
        self._items: dict[str, Evidence] = {}

    def on_mount(self) -> None:
        for label in ("id", "metric", "status", "value / θ", "window", "sub"):
            self.add_column(label, key=label)

    def show(self, assessment: Assessment | None) -> None:
        """Fill the table; the cursor goes to the worst item."""
        self.clear()
        items = ordered(assessment.evidence) if assessment else []
        self._items = {e.id: e for e in items}
        for e in items:
            label = f"{e.status} major" if e.severity == "major" else e.status
            status = Text(label, style=STATUS_STYLES[e.status])
            window = f"{e.t_start:g}–{e.t_end:g}s"
            self.add_row(e.id, SHORT_NAMES.get(e.metric, e.metric), status, _value(e), window,
                         "" if e.subtask is None else str(e.subtask), key=e.id)
        # A fixed height (header + rows, at most MAX_ROWS): no layout pass to find it.
        self.styles.height = min(MAX_ROWS, len(items)) + 1 + self.styles.gutter.height
        if not items:
            self.post_message(self.Selected(None))

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        event.stop()
        key = event.row_key.value
        self.post_message(self.Selected(self._items.get(key) if key else None))
