"""The colour band of a quality score, shared by every view that shows a score.

A presentation rule, so it lives with the widgets; the command line's summary table
(``commands/summary.py``) colours its scores the same way. Importing this module
imports nothing of Textual.
"""

from __future__ import annotations


def score_style(score: float) -> str:
    """Colour band of a score: green >= 7, yellow >= 4, red below."""
    return "green" if score >= 7.0 else "yellow" if score >= 4.0 else "red"
