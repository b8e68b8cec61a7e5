"""Shared fixtures: the real G1 dataset beside the project, temp recordings trees; no
test may leave the state-folder log open."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REAL_DATA = ROOT.parent / "shared" / "data" / "g1_inspire_pick_bottle"


def _require(path: Path) -> Path:
    if path.is_dir():
        return path
    msg = f"real G1 dataset not found at {path}"
    if os.environ.get("CI", "").lower() == "true":
        pytest.fail(f"{msg}: CI always has it, so this is an error")
    pytest.skip(f"{msg} (tests on real data need ../shared/data beside the project)")


@pytest.fixture(scope="session")
def real_data_dir() -> Path:
    """The 12-episode real G1 Inspire LeRobot v2.1 dataset (read-only)."""
    return _require(REAL_DATA)


@pytest.fixture(autouse=True)
def _no_leaked_log_handler():
    """A command run in-process must take its log file handler away when it ends
    (``dqaf_tui.logs``): one left behind would write every later test's records.
    import-linter's in-process ``lint_imports()`` runs ``logging.config.dictConfig``,
    which disables every logger that exists then: the package's are enabled again."""
    yield
    import logging

    from dqaf_tui.logs import stop_logging

    for name, lg in list(logging.root.manager.loggerDict.items()):
        if name.split(".")[0] == "dqaf_tui" and isinstance(lg, logging.Logger):
            lg.disabled = False
    leaked = [h for h in logging.getLogger().handlers if type(h).__name__ == "_StateLog"]
    if leaked:
        stop_logging()
        pytest.fail(f"a test left the state-folder log open: {leaked}")
