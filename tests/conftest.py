"""Shared fixtures: the real G1 dataset beside the project, temp recordings trees."""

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
