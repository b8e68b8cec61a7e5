"""Calibration of thresholds from expert demonstrations (``calibrate``).

For each metric k and level (episode, segment), over the experts' values (one per
expert episode at the episode level; every expert segment pooled at the segment level):

- ``theta_k = max(P_p(values), floor_k)`` with ``p`` = 95 by default;
- ``w_k = max(P_p(values) - P50(values), spread_floor_k)``.

Floors keep a metric that experts never trigger (saturation = 0 in every segment)
from getting a zero threshold. Undefined values (None/NaN) are left out. The result
records its provenance (experts, count, percentile, version) and is deterministic:
the same experts give the same thresholds, byte for byte in the task file.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tomlkit

from dqaf_tui import __version__
from dqaf_tui.analysis.metrics import METRICS
from dqaf_tui.analysis.telemetry import TelemetryMeasurement
from dqaf_tui.errors import TaskFileError
from dqaf_tui.task import MetricThreshold, Thresholds

MIN_EXPERTS = 5


def _level(values: Sequence[float], percentile: float, floor: float,
           spread_floor: float) -> MetricThreshold | None:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return None
    hi = float(np.percentile(v, percentile))
    mid = float(np.percentile(v, 50.0))
    return MetricThreshold(threshold=round(max(hi, floor), 6),
                           spread=round(max(hi - mid, spread_floor), 6))


def calibrate(measurements: Sequence[TelemetryMeasurement], expert_ids: Sequence[str],
              percentile: float = 95.0, segment_seconds: float = 2.5) -> Thresholds:
    """Thresholds from the experts' measurements (see module docstring)."""
    episode: dict[str, MetricThreshold] = {}
    segment: dict[str, MetricThreshold] = {}
    for name, m in METRICS.items():
        ep_vals = [meas.episode_values.get(name) for meas in measurements]
        seg_vals: list[float] = []
        for meas in measurements:
            seg_vals.extend(float(x) for x in meas.segment_values(name))
        for table, vals in ((episode, ep_vals), (segment, seg_vals)):
            lv = _level(vals, percentile, m.threshold_floor, m.spread_floor)  # type: ignore[arg-type]
            if lv is not None:
                table[name] = lv
    return Thresholds(source="calibrated", percentile=percentile, experts=list(expert_ids),
                      n_experts=len(measurements), version=__version__,
                      segment_seconds=segment_seconds, episode=episode, segment=segment)


def relative_ids(paths: Sequence[Path], task_file: Path) -> list[str]:
    """Expert paths as written into the task file: relative to its folder when possible."""
    base = task_file.resolve().parent
    out = []
    for p in paths:
        try:
            out.append(Path(os.path.relpath(p.resolve(), base)).as_posix())
        except ValueError:  # another drive
            out.append(p.resolve().as_posix())
    return out


def write_thresholds(task_file: Path, thresholds: Thresholds) -> None:
    """Replace the ``[thresholds]`` table of the task file, keeping everything else
    (comments and formatting included). The file is replaced atomically."""
    try:
        doc = tomlkit.parse(task_file.read_text(encoding="utf-8"))
    except (OSError, tomlkit.exceptions.TOMLKitError) as e:
        raise TaskFileError(task_file, f"cannot be updated ({e})") from None
    data = thresholds.model_dump(exclude_none=True)
    table = tomlkit.table()
    for key in ("source", "percentile", "experts", "n_experts", "version", "segment_seconds"):
        if key in data:
            table.add(key, data[key])
    for level in ("episode", "segment"):
        sub = tomlkit.table()
        for metric, vals in data[level].items():
            inline = tomlkit.inline_table()
            inline.update(vals)
            sub.add(metric, inline)
        table.add(level, sub)
    if "thresholds" in doc:
        del doc["thresholds"]
    doc.add("thresholds", table)
    tmp = task_file.with_name(task_file.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc), encoding="utf-8")
    os.replace(tmp, task_file)
