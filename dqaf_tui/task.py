"""The task file (TOML): plan, reference demonstration, coaching text, thresholds.

Contract (``interfaces.md``): unknown keys are an error naming the key; relative paths
resolve against the task file's folder; a reference frame's ``subtask`` is a 1-based
index into ``plan``. ``[thresholds]`` is written by ``calibrate`` and may be edited.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from dqaf_tui.errors import TaskFileError
from dqaf_tui.robots import PROFILES

TASK_FILE_NAME = "task.toml"
#: The paper's pilot study: "successful if total error count is three or less".
MAX_MAJOR_FOR_PASS = 3


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False)


class ReferenceFrame(_Strict):
    """A captioned instant of the reference demonstration."""

    t: float = Field(ge=0.0)
    subtask: int = Field(ge=1)
    caption: str


class Reference(_Strict):
    """The expert demonstration(s) that anchor the task's progress."""

    episode: Path | None = None
    episodes: list[Path] = Field(default_factory=list)  # more references, more robust
    frames: list[ReferenceFrame] = Field(default_factory=list)

    @property
    def all_episodes(self) -> list[Path]:
        return ([self.episode] if self.episode else []) + list(self.episodes)


class MetricThreshold(_Strict):
    """``threshold`` theta_k and ``spread`` w_k of one metric at one level."""

    threshold: float
    spread: float = Field(gt=0.0)


class Thresholds(_Strict):
    """Per-metric thresholds at the episode and segment level, with provenance."""

    source: Literal["calibrated", "manual"] = "calibrated"
    percentile: float = Field(default=95.0, gt=0.0, le=100.0)
    experts: list[str] = Field(default_factory=list)
    n_experts: int = 0
    version: str = ""
    segment_seconds: float | None = None
    #: shortest still run inside the task that is a hesitation (s; from the experts)
    static_min_run_s: float | None = Field(default=None, gt=0.0)
    #: ``<metric>.<level>: why`` for each threshold that fell back to its floor
    floored: list[str] = Field(default_factory=list)
    episode: dict[str, MetricThreshold] = Field(default_factory=dict)
    segment: dict[str, MetricThreshold] = Field(default_factory=dict)


class McapTopics(_Strict):
    """Topic mapping for MCAP recordings (auto-detected when absent)."""

    state_topic: str | None = None
    command_topic: str | None = None
    image_topics: list[str] = Field(default_factory=list)


class AnalysisSettings(_Strict):
    """Tunable constants of the method (defaults from ``method.md``)."""

    segment_seconds: float = Field(default=2.5, gt=0.0)
    update_seconds: float = Field(default=2.5, gt=0.0)
    near_fraction: float = Field(default=0.1, ge=0.0, le=1.0)
    weights: dict[str, float] = Field(default_factory=dict)
    #: most major errors a passing take may have (the paper's pilot study: 3)
    max_major_for_pass: int = Field(default=MAX_MAJOR_FOR_PASS, ge=0)


class Task(_Strict):
    """A task: what the operator must do and how to judge it."""

    name: str
    description: str = ""
    robot: str | None = None
    plan: list[str] = Field(default_factory=list)
    coaching: str = ""
    reference: Reference | None = None
    thresholds: Thresholds | None = None
    mcap: McapTopics | None = None
    analysis: AnalysisSettings = Field(default_factory=AnalysisSettings)

    #: The file this task was loaded from (not part of the TOML).
    source_path: Path | None = Field(default=None, exclude=True)

    @model_validator(mode="after")
    def _check(self) -> Task:
        if self.robot is not None and self.robot not in PROFILES:
            raise ValueError(f"robot: unknown profile {self.robot!r} "
                             f"(known: {', '.join(sorted(PROFILES))})")
        if self.reference is not None:
            for f in self.reference.frames:
                if self.plan and f.subtask > len(self.plan):
                    raise ValueError(f"reference.frames: subtask {f.subtask} is beyond the "
                                     f"plan's {len(self.plan)} steps")
        return self


def default_task(name: str = "default", description: str = "") -> Task:
    """Built-in defaults when no task file is given or found (reported as such)."""
    return Task(name=name, description=description)


def _format_validation(err: ValidationError) -> str:
    parts = []
    for e in err.errors():
        loc = ".".join(str(x) for x in e["loc"]) or "(top level)"
        if e["type"] == "extra_forbidden":
            parts.append(f"unknown key '{loc}'")
        else:
            parts.append(f"{loc}: {e['msg']}")
    return "; ".join(parts)


def _resolve(base: Path, p: Path | None) -> Path | None:
    if p is None:
        return None
    p = p.expanduser()
    return p if p.is_absolute() else (base / p)


def load_task(path: Path | str) -> Task:
    """Read and validate a task file; raise :class:`TaskFileError` naming the problem."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise TaskFileError(path, "no such task file") from None
    except IsADirectoryError:
        raise TaskFileError(path, "is a directory, not a task file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise TaskFileError(path, f"cannot be read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise TaskFileError(path, f"is not valid TOML ({e})") from None
    try:
        task = Task.model_validate(raw)
    except ValidationError as e:
        raise TaskFileError(path, _format_validation(e)) from None
    base = path.resolve().parent
    if task.reference is not None:
        task.reference.episode = _resolve(base, task.reference.episode)
        task.reference.episodes = [p for p in (_resolve(base, q) for q in
                                               task.reference.episodes) if p is not None]
    task.source_path = path.resolve()
    return task


def find_task_file(episode_path: Path, max_up: int = 3) -> Path | None:
    """The ``task.toml`` next to an episode: in its folder or up to ``max_up`` parents."""
    p = episode_path.resolve()
    candidates = [p] if p.is_dir() else []
    candidates += list(p.parents)[:max_up]
    for d in candidates:
        f = d / TASK_FILE_NAME
        if f.is_file():
            return f
    return None
