"""Per-episode answer schemas (pydantic ``create_model``), passed as ``format``.

The grammar the server derives from the schema bounds what the model can say: the
subtask index is an enum of ``1..L`` for this task's plan, completion is ``0..100``,
strings have a maximum length, evidence ids are an enum of the assessment's ids and the
number of feedback items is at most the number of evidence items (1 when there is
none). The same models validate the answers (the grammar is not trusted alone).
Schemas are sent with ``$defs`` inlined, since not every server grammar follows ``$ref``.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, create_model

RATIONALE_MAX = 300
WHAT_MAX = 240
CHANGE_MAX = 300
_STRICT = ConfigDict(extra="forbid")
_Severity = Literal["major", "minor"]


# The field types below are built at run time for pydantic's ``create_model``: these
# two helpers hand them over as values (``Any``), not as annotations mypy would check.
def _enum(values: tuple[Any, ...]) -> Any:
    return Literal[values]


def _list_of(item: Any) -> Any:
    return list[item]


@lru_cache(maxsize=32)
def semantic_answer_model(plan_len: int, rationale_max: int = RATIONALE_MAX) -> type[BaseModel]:
    """``{subtask: 1..L, completion: 0..100, rationale: str, anomaly: bool}`` for a plan
    of ``plan_len`` steps (at least 1)."""
    n = max(1, plan_len)
    return create_model(
        f"SemanticAnswer{n}", __config__=_STRICT,
        subtask=(_enum(tuple(range(1, n + 1))),
                 Field(description=f"the active subtask, 1..{n} (index into the plan)")),
        completion=(int, Field(ge=0, le=100, description="completion of that subtask, %")),
        rationale=(str, Field(max_length=rationale_max,
                              description="one or two sentences: what the frames show")),
        anomaly=(bool, Field(description="true if something is wrong: regression, "
                                         "backtracking, a scene unlike the expected state")),
    )


def feedback_answer_model(evidence_ids: tuple[str, ...], plan_len: int, duration: float,
                          max_items: int | None = None) -> type[BaseModel]:
    """``{items: [...]}`` with at most ``max_items`` (default ``len(evidence_ids)``, 1
    when there is no evidence) items, ids from ``evidence_ids``, subtask in ``1..L``,
    times in ``[0, duration]``."""
    max_items = max_items or max(1, len(evidence_ids))
    if plan_len >= 1:
        subtask: Any = (_enum(tuple(range(1, plan_len + 1))) | None,
                        Field(description=f"subtask of the plan, 1..{plan_len}"))
    else:
        subtask = (None, Field(default=None, description="no plan: always null"))
    if evidence_ids:
        cites: Any = (_list_of(_enum(evidence_ids)),
                      Field(min_length=1, max_length=len(evidence_ids),
                            description="ids of the evidence items this advice is based on"))
    else:
        cites = (list[str], Field(max_length=0, description="no evidence: empty"))
    # the prompt states the duration to 0.01 s: accept that rounding, up to 0.01 s over
    hi = max(0.0, math.ceil(float(duration) * 100.0) / 100.0)
    item = create_model(
        "FeedbackAnswerItem", __config__=_STRICT,
        what=(str, Field(min_length=1, max_length=WHAT_MAX, description="what went wrong")),
        subtask=subtask,
        t_start=(float, Field(ge=0.0, le=hi, description="start of the window, s")),
        t_end=(float, Field(ge=0.0, le=hi, description="end of the window, s")),
        change=(str, Field(min_length=1, max_length=CHANGE_MAX,
                           description="what to do differently next time")),
        evidence=cites,
        severity=(_Severity, Field(description="as in the evidence")),
    )
    return create_model(
        "FeedbackAnswer", __config__=_STRICT,
        items=(_list_of(item), Field(min_length=1, max_length=max_items)),
    )


def inline_refs(schema: dict[str, Any]) -> dict[str, Any]:
    """The schema with every ``{"$ref": "#/$defs/X"}`` replaced by the definition."""
    defs = schema.get("$defs", {})

    def walk(node: Any) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                return walk(defs[ref.split("/")[-1]])
            return {k: walk(v) for k, v in node.items() if k != "$defs"}
        if isinstance(node, list):
            return [walk(v) for v in node]
        return node

    return walk(schema)


def schema_of(model: type[BaseModel]) -> dict[str, Any]:
    """The JSON schema sent as ``format`` (``$defs`` inlined)."""
    return inline_refs(model.model_json_schema())
