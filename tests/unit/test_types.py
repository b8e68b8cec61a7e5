"""The package type-checks: mypy passes on the files ``[tool.mypy]`` names (the core,
the command line and the TUI).

It runs ``python -m mypy`` from the project root exactly as a developer does, so the
configuration in ``pyproject.toml`` (files, strictness, the untyped third-party
modules) is the one tested. The cache is the project's ``.mypy_cache``: a few seconds
once warm, about 15 s cold.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_mypy_passes_on_the_package() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "mypy", "--cache-dir", str(ROOT / ".mypy_cache")],
        cwd=ROOT, capture_output=True, text=True, timeout=600, check=False)
    assert out.returncode == 0, (
        f"mypy exited with {out.returncode}:\n{out.stdout}{out.stderr}")
