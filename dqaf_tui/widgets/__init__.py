"""Widgets of the operator TUI: each draws one part of an assessment or the queue."""
