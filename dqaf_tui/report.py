"""The per-episode report (``interfaces.md``): the Assessment, as pydantic models.

This is the one record of an assessment: printed by ``analyze --json``, stored in the
store, shown by the screens. Every verdict can be traced from it alone (requirement
R5): metrics, thresholds and their source, per-segment statuses, the semantic trace,
the evidence with stable ids, the error counts and the feedback citing evidence ids.
Field names are a stable interface: add freely, rename nothing.
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

SCHEMA_VERSION = 1

Status = Literal["ok", "near", "exceed"]
#: An evidence item may also be ``info``: a fact for curation (an idle lead-in or
#: lead-out), never an error.
EvidenceStatus = Literal["ok", "near", "exceed", "info"]
Severity = Literal["major", "minor"]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid")


class EpisodeInfo(_Model):
    id: str
    path: str
    format: str
    task: str | None = None
    operator: str | None = None
    duration_s: float
    frames: int
    fps: float
    status: str
    robot: str = ""
    cameras: list[str] = Field(default_factory=list)
    warnings: list[str] = Field(default_factory=list)


class Quality(_Model):
    """``score`` q in [0, 10] (joint, with semantics when present), ``telemetry_score``
    from telemetry alone, ``semantic_score`` the semantic subscore in [0, 1] x 10."""

    score: float
    telemetry_score: float
    semantic_score: float | None = None
    subscores: dict[str, float] = Field(default_factory=dict)


class ThresholdInfo(_Model):
    source: Literal["calibrated", "uncalibrated", "manual"]
    values: dict[str, float] = Field(default_factory=dict)
    spreads: dict[str, float] = Field(default_factory=dict)
    segment_values: dict[str, float] = Field(default_factory=dict)
    segment_spreads: dict[str, float] = Field(default_factory=dict)
    n_experts: int = 0
    notes: list[str] = Field(default_factory=list)


class Segment(_Model):
    index: int
    t_start: float
    t_end: float
    metrics: dict[str, float | None] = Field(default_factory=dict)
    status: dict[str, Status] = Field(default_factory=dict)


class SemanticUpdate(_Model):
    """One row of the semantic trace H: ``progress = 100 / L * ((subtask - 1) +
    completion / 100)``; ``subtask`` is 1-based into the plan."""

    t: float
    progress: float = Field(ge=0.0, le=100.0)
    subtask: int = Field(ge=1)
    completion: float = Field(ge=0.0, le=100.0)
    rationale: str = ""
    anomaly: bool = False
    source: Literal["vlm", "kinematic"] = "kinematic"
    confidence: Literal["high", "low"] = "high"


class Evidence(_Model):
    id: str
    kind: Literal["telemetry", "semantic"]
    metric: str
    value: float | None = None
    threshold: float | None = None
    status: EvidenceStatus = "exceed"
    severity: Severity = "minor"
    t_start: float
    t_end: float
    subtask: int | None = None
    source: str = ""
    detail: str = ""
    segments: list[int] = Field(default_factory=list)


class Trim(_Model):
    """The idle ends of an episode and the trim suggested for curation (seconds).

    ``lead_in_s`` / ``lead_out_s``: stillness before the first and after the last
    deliberate motion; ``cut_start_s`` / ``cut_end_s``: what to cut at each end (the
    idle end less a margin kept before and after the motion); the kept span is
    ``[cut_start_s, duration_s - cut_end_s]``."""

    lead_in_s: float = 0.0
    lead_out_s: float = 0.0
    cut_start_s: float = 0.0
    cut_end_s: float = 0.0


class ErrorCounts(_Model):
    major: int = 0
    minor: int = 0


class FeedbackWhere(_Model):
    subtask: int | None = None
    t_start: float
    t_end: float


class FeedbackItem(_Model):
    what: str
    where: FeedbackWhere
    change: str
    evidence: list[str] = Field(default_factory=list)
    severity: Severity = "minor"
    source: Literal["template", "llm"] = "template"


class Provenance(_Model):
    version: str
    semantic_backend: str = "none"
    feedback_backend: str = "template"
    task_source: str = "defaults"
    models: dict[str, str] = Field(default_factory=dict)
    notes: list[str] = Field(default_factory=list)
    timings_ms: dict[str, float] = Field(default_factory=dict)


class Assessment(_Model):
    """The full report of one episode."""

    schema_version: int = SCHEMA_VERSION
    episode: EpisodeInfo
    quality: Quality
    metrics: dict[str, float | None]
    thresholds: ThresholdInfo
    segments: list[Segment] = Field(default_factory=list)
    semantic_trace: list[SemanticUpdate] = Field(default_factory=list)
    kinematic_trace: list[SemanticUpdate] = Field(default_factory=list)
    evidence: list[Evidence] = Field(default_factory=list)
    errors: ErrorCounts = Field(default_factory=ErrorCounts)
    verdict: Literal["pass", "fail"]
    verdict_basis: str = "telemetry"
    plan: list[str] = Field(default_factory=list)
    plan_completed: bool | None = None
    trim: Trim | None = None
    feedback: list[FeedbackItem] = Field(default_factory=list)
    provenance: Provenance

    def evidence_by_id(self) -> dict[str, Evidence]:
        return {e.id: e for e in self.evidence}


class ReadFailure(_Model):
    """The JSON line printed for an episode that could not be read or assessed."""

    schema_version: int = SCHEMA_VERSION
    episode: dict[str, str]
    error: str
