"""A block of rich Text whose height is its number of lines (no wrapping).

``Static.update`` asks for a new layout of the whole screen on every change; this
widget repaints only, and asks for a layout only when its number of lines changes.
For texts the screens rewrite often: evidence detail, captions, live titles."""

from __future__ import annotations

from rich.text import Text
from textual.widget import Widget


class TextBlock(Widget):
    DEFAULT_CSS = """
    TextBlock { height: 1; }
    """

    def __init__(self, text: Text | str = "", *, id: str | None = None,
                 classes: str | None = None) -> None:
        super().__init__(id=id, classes=classes)
        self._text = Text(text) if isinstance(text, str) else text

    def update(self, text: Text | str) -> None:
        self._text = Text(text) if isinstance(text, str) else text
        lines = self._text.plain.count("\n") + 1
        self.styles.height = lines + self.styles.gutter.height
        self.refresh()

    def render(self) -> Text:
        return self._text
