"""Chart lines drawn once per change: rich ``Text`` lines to ``Strip`` objects.

A widget's ``render()`` result goes through Textual's text layout on every repaint
(wrapping, a style resolved per cell); a chart whose lines are already as wide as the
widget needs none of it. :class:`LineCache` converts the lines once per change of
data, size or widget style and hands them out line by line (Textual's line API), with
the colours Textual's own rendering gives: each rich style is resolved against the
app's ANSI theme on top of the widget's own style, as ``Content`` does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from typing import Any

from rich.console import Console
from rich.segment import Segment
from rich.style import Style as RichStyle
from rich.text import Text
from textual.strip import Strip
from textual.style import Style
from textual.widget import Widget


def text_segments(text: Text, console: Console) -> Iterable[Segment]:
    """The segments of one line of ``text``, its base style included (``Text.render``
    leaves out the base style of a text without spans)."""
    if text.style and not text.spans:
        return [Segment(text.plain, console.get_style(text.style))]
    return text.render(console, end="")


def text_strips(widget: Widget, lines: Sequence[Text], width: int) -> list[Strip]:
    """``lines`` as strips exactly ``width`` cells wide (cut or padded with the widget's
    background), styled as ``widget.render()`` would style them."""
    app = widget.app
    console, theme = app.console, app.ansi_theme
    base = widget.visual_style
    blank = base.rich_style
    resolved: dict[RichStyle, RichStyle] = {}

    def resolve(style: RichStyle | None) -> RichStyle:
        if not style:
            return blank
        out = resolved.get(style)
        if out is None:
            out = resolved[style] = (base + Style.from_rich_style(style, theme)).rich_style
        return out

    strips = []
    for text in lines:
        segments = [Segment(s.text, resolve(s.style)) for s in text_segments(text, console)
                    if s.text]
        strips.append(Strip(segments).crop_extend(0, width, blank))
    return strips


class LineCache:
    """The strips of one widget, rebuilt only when its data, size or style changed.

    ``build(width, height)`` gives the widget's lines as rich Text; :meth:`line` returns
    line ``y`` (a blank strip past the end). Call :meth:`invalidate` when the data
    changes (then ``widget.refresh()`` to repaint)."""

    def __init__(self, widget: Widget, build: Callable[[int, int], Sequence[Text]]) -> None:
        self._widget = widget
        self._build = build
        self._key: tuple[Any, ...] | None = None
        self._strips: list[Strip] = []

    def invalidate(self) -> None:
        self._key = None

    def line(self, y: int) -> Strip:
        w = self._widget
        width, height = w.size
        key = (width, height, w.visual_style)
        if key != self._key:
            self._strips = text_strips(w, self._build(width, height), width)
            self._key = key
        if 0 <= y < len(self._strips):
            return self._strips[y]
        return Strip.blank(width, w.visual_style.rich_style)
