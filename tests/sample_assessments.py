"""Assessments of the shipped sample episodes by the real pipeline, with the sample
task (its reference demos, so the progress trace is the kinematic one): what the
episode screen shows of a real take (per-step traces read from the recording, the
operator's and the expert's camera frames). Computed once per test process."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from dqaf_tui.analysis.pipeline import assess
from dqaf_tui.report import Assessment
from dqaf_tui.session import Session
from dqaf_tui.sources.unitree_json import read_unitree_episode

SAMPLES = Path(__file__).resolve().parents[1] / "sample_episodes" / "pick_can"


@cache
def _assessed(name: str) -> str:
    session = Session(task_file=SAMPLES / "task.toml")
    task, source = session.task_for(SAMPLES / name)
    episode = read_unitree_episode(SAMPLES / name)
    return assess(episode, task, session.backends_for(task),
                  session.context(source)).model_dump_json()


def sample_assessment(name: str = "episode_0001") -> Assessment:
    """A fresh copy of the assessment of sample episode ``name`` (``experts/...`` too)."""
    return Assessment.model_validate_json(_assessed(name))
