"""Text that wraps to its widget's width, laid out again only when its height changes.

``Static.update`` asks for a layout of the whole screen on every change: the screen
measures every widget again before it can repaint. The feedback and the evidence detail
change with every episode the operator steps to but mostly keep their number of lines;
:class:`WrappedText` measures the new text at its current width and repaints only when
that number is unchanged.
"""

from __future__ import annotations

from textual.visual import VisualType, visualize
from textual.widgets import Static


class WrappedText(Static):
    """A :class:`~textual.widgets.Static` whose updates keep the layout when they can
    (see module docstring)."""

    def update(self, content: VisualType = "", *, layout: bool | None = None) -> None:
        """Show ``content``. ``layout`` None: lay the screen out again only if the
        content's height at the widget's current width differs from its height now
        (always before the widget's first layout)."""
        if layout is None:
            width, height = self.size
            visual = visualize(self, content)
            # Textual's Widget passes its styles as these rules too (widget.py)
            layout = not width or visual.get_height(self.styles, width) != height  # type: ignore[arg-type]
        super().update(content, layout=layout)
