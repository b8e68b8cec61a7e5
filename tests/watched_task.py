"""The task of the watcher's model tests: a simulated ``pick can`` task folder whose
expert reference has head-camera images and captions (what the VLM stage needs)."""

from __future__ import annotations

from pathlib import Path

from dqaf_tui.simulate import simulate

TASK = "pick can"


def captioned_task(folder: Path) -> Path:
    """Write the task into ``folder / TASK``; returns its ``task.toml``."""
    src = simulate(folder / TASK, n_good=0, n_bad=0, n_experts=1, seed=3, images=True,
                   cameras=("color_0",), expert_images="reference")
    assert src.task_file is not None
    return src.task_file
