"""Running a command where a folder cannot be written: a real read-only file system
for root (whom permissions do not stop), the folder's permissions otherwise."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import pytest


def read_only_command(folder: Path, argv: list[str]) -> list[str]:
    """``argv`` to run so that ``folder`` is read-only for it. For root: a read-only
    bind mount of ``folder`` in a mount namespace of its own (``unshare -m``; the test
    is skipped where that is not allowed). For anyone else the caller makes the folder
    read-only with ``chmod``, which this leaves to it."""
    if os.geteuid() != 0:
        return argv
    if shutil.which("unshare") is None:
        pytest.skip("root needs unshare(1) to make a read-only folder")
    if subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode != 0:
        pytest.skip("unshare -m is not allowed here")
    script = 'mount --bind "$1" "$1" && mount -o remount,bind,ro "$1" && shift && exec "$@"'
    return ["unshare", "-m", "sh", "-c", script, "sh", str(folder), *argv]
