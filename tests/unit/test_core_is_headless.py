"""The headless core never imports Textual (the TUI only displays and forwards keys)."""

from __future__ import annotations

import subprocess
import sys

CORE = ["dqaf_tui.episode", "dqaf_tui.robots", "dqaf_tui.task", "dqaf_tui.report",
        "dqaf_tui.runtime", "dqaf_tui.sources.unitree_json", "dqaf_tui.sources.detect",
        "dqaf_tui.sources.frame_at", "dqaf_tui.analysis.pipeline", "dqaf_tui.session",
        "dqaf_tui.handles", "dqaf_tui.batch", "dqaf_tui.watch.queue_model",
        "dqaf_tui.analytics.collect", "dqaf_tui.analytics.operator_progress",
        "dqaf_tui.widgets.score_style", "dqaf_tui.cli", "dqaf_tui.commands.analyze"]


def test_core_modules_do_not_import_textual() -> None:
    code = ("import sys\n" + "".join(f"import {m}\n" for m in CORE)
            + "bad = [m for m in sys.modules if m == 'textual' or m.startswith('textual.')]\n"
            + "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "", f"textual imported by the core: {out.stdout}"


def test_import_linter_contract_holds() -> None:
    from importlinter.cli import lint_imports

    assert lint_imports() == 0
