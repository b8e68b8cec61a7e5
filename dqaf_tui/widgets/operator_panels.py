"""The text panels of the operator progress screen: title, summary, issues, episodes.

Each is a function of an :class:`~dqaf_tui.analytics.operator_progress.OperatorProgress`
returning rich Text in fixed columns that fit 78 cells (an 80-column terminal).
"""

from __future__ import annotations

from rich.text import Text

from dqaf_tui.analytics.curves import WINDOW
from dqaf_tui.analytics.operator_progress import ISSUE_WINDOW, OperatorProgress

TABLE_ROWS = 15
KEY_WIDTH = 20
_VERDICT = {"pass": "green", "fail": "red"}


def _num(value: float | None, digits: int = 1, width: int = 5) -> str:
    return ("-" if value is None else f"{value:.{digits}f}").rjust(width)


def title_text(view: OperatorProgress, index: int, count: int) -> Text:
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(" Progress ", style="bold reverse")
    text.append(f" {view.operator}", style="bold")
    if view.task:
        text.append(f" · {view.task}")
    if count > 1:
        text.append(f"   view {index + 1} of {count}", style="dim")
    return text


def success_text(view: OperatorProgress) -> str:
    row = view.summary
    if row is None or row.success_rate is None:
        return "-"
    return f"{row.success_rate:.0f}% ({row.n_pass} of {row.n})"


def summary_text(view: OperatorProgress) -> Text:
    """Mean ± SEM over all the view's episodes, then the rolling average of the last."""
    row, last = view.summary, view.latest
    text = Text(no_wrap=True, overflow="ellipsis")
    if row is None or last is None:
        return text
    text.append(f"{'':12}{'score':14}{'major errors':14}{'time (s)':14}success\n",
                style="dim")
    text.append(f"{f'all {row.n} ep.':12}", style="bold")
    text.append(f"{row.score.text(2):14}{row.major.text(2):14}"
                f"{row.completion_time.text(1):14}")
    text.append(success_text(view) + "\n",
                style="green" if (row.success_rate or 0) >= 50 else "red")
    text.append(f"{f'last {min(row.n, WINDOW)} avg':12}", style="bold")
    text.append(f"{_num(last.score_avg, 2).strip():14}{_num(last.major_avg, 2).strip():14}"
                f"{_num(last.duration_avg).strip():14}", style="bold cyan")
    return text


def issues_text(view: OperatorProgress) -> Text:
    """The top recurring major issues, each with the newest advice for it."""
    if not view.issues:
        window = min(len(view.lines), ISSUE_WINDOW)
        where = "the only episode" if window == 1 else f"the last {window} episodes"
        return Text(f"no major errors in {where}", style="green")
    text = Text()
    for n, issue in enumerate(view.issues, start=1):
        if n > 1:
            text.append("\n")
        text.append(f"{n}. ", style="bold")
        text.append(issue.title, style="bold red" if n == 1 else "red")
        text.append("\n   → ", style="dim")
        text.append(issue.change or "no feedback item cites it", style=(
            "italic" if issue.change else "dim italic"))
    return text


def _short(key: str) -> str:
    return key if len(key) <= KEY_WIDTH else "…" + key[-(KEY_WIDTH - 1):]


def episodes_text(view: OperatorProgress, rows: int = TABLE_ROWS) -> Text:
    """The last ``rows`` episodes, oldest first; ``avg`` columns are rolling averages."""
    text = Text(no_wrap=True, overflow="ellipsis")
    text.append(f"{'#':>3}  {'episode':{KEY_WIDTH}}  score   avg  major  avg  minor"
                "  time s   avg", style="dim")
    for line in view.lines[-rows:]:
        text.append(f"\n{line.number:>3}  {_short(line.key):{KEY_WIDTH}}  ")
        text.append(_num(line.score), style=_VERDICT.get(line.verdict or "", ""))
        text.append(_num(line.score_avg, 2, 6), style="cyan")
        major = "-" if line.major is None else f"{line.major:.0f}"
        minor = "-" if line.minor is None else str(line.minor)
        text.append(f"{major:>7}")
        text.append(_num(line.major_avg, 1, 5), style="cyan")
        text.append(f"{minor:>7}{_num(line.duration_s, 1, 8)}")
        text.append(_num(line.duration_avg, 1, 6), style="cyan")
    return text


def empty_text(view: OperatorProgress, others: list[str]) -> Text:
    text = Text(f"No assessed episodes of operator {view.operator} yet.", style="bold")
    text.append("\nEach episode appears here once it is assessed (expert episodes are "
                "not counted).", style="dim")
    if others:
        text.append(f"\nOther operators in this store: {', '.join(others)}.")
    return text
