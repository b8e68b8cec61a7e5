"""``python -m dqaf_tui`` is the ``dqaf-tui`` command."""

from dqaf_tui.cli import program

program()
