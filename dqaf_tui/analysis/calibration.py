"""Calibration of thresholds from expert demonstrations (``calibrate``).

For each metric k and level (episode, segment), over the experts' values (one per
expert episode at the episode level; every expert segment pooled at the segment level):

- ``theta_k = max(P_p(values), floor_k)`` with ``p`` = 95 by default;
- ``w_k = max(P_p(values) - P50(values), spread_floor_k)``.

Floors keep a metric that experts never trigger (saturation = 0 in every segment)
from getting a zero threshold. Experts are smoother than the operators they judge:
where their values are degenerate (the P95 lies below the floor, typically because
nearly all values are 0) the percentile says nothing about normal behaviour, and the
floor, which each metric documents with its physical meaning (``metrics/*.py``:
e.g. a hesitation over half a segment, a third hand transition in one segment), is the
threshold. A metric may also bound its threshold from below relative to the experts'
median (``median_margin``: LDLJ, where smooth experts give a P95 barely above their
median). Each such fallback is recorded in ``Thresholds.floored`` with its reason,
so the report and ``calibrate``'s output say which thresholds the experts did not set.

The shortest hesitation, ``static_min_run_s``, is calibrated too: the P_p of the
experts' longest still run inside the task, clipped to ``[1 s, 2.5 s]`` (a
grasp-settle pause of half a second is normal; a 5 s stall must stay a hesitation).
:func:`calibrate_episodes` measures the experts with it.

Undefined values (None/NaN) are left out. The result records its provenance (experts,
count, percentile, version) and is deterministic: the same experts give the same
thresholds, byte for byte in the task file.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import tomlkit

from dqaf_tui import __version__
from dqaf_tui.analysis.metrics import METRICS, MetricConfig
from dqaf_tui.analysis.telemetry import TelemetryMeasurement, measure
from dqaf_tui.episode import Episode
from dqaf_tui.errors import TaskFileError
from dqaf_tui.task import MetricThreshold, Thresholds

MIN_EXPERTS = 5
#: Bounds of the calibrated shortest hesitation (s): see the module docstring.
MIN_RUN_BOUNDS = (MetricConfig.static_min_run_s, 2.5)
#: A value at or below this counts as zero when saying why a floor was used.
ZERO = 1e-9


def _level(values: Sequence[float | None], percentile: float, floor: float,
           spread_floor: float, median_margin: float = 0.0
           ) -> tuple[MetricThreshold | None, str | None]:
    """The threshold of one metric at one level, and why a floor was used (or None):
    ``theta = max(P_p, floor, P50 + median_margin)``."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=np.float64)
    if v.size == 0:
        return None, None
    hi = float(np.percentile(v, percentile))
    mid = float(np.percentile(v, 50.0))
    relative = mid + median_margin if median_margin > 0 else -np.inf
    why = None
    if hi < max(floor, relative):
        if floor >= relative:
            zeros = int(np.count_nonzero(np.abs(v) <= ZERO))
            why = (f"the experts' P{percentile:g} {hi:.4g} is below the physical floor "
                   f"{floor:g}")
            if zeros:
                why += f" ({zeros} of {v.size} expert values are 0)"
        else:
            why = (f"the experts' P{percentile:g} {hi:.4g} lies within {median_margin:g} "
                   f"of their median {mid:.4g}: threshold {relative:.4g}")
    lv = MetricThreshold(threshold=round(max(hi, floor, relative), 6),
                         spread=round(max(hi - mid, spread_floor), 6))
    return lv, why


def min_run_from(measurements: Sequence[TelemetryMeasurement], percentile: float = 95.0
                 ) -> float:
    """The shortest hesitation (s): P_p of the experts' longest still run inside the
    task, clipped to ``MIN_RUN_BOUNDS``."""
    longest = [m.values.evidence["static_fraction"].scalars.get("longest_still_s", 0.0)
               for m in measurements]
    p = float(np.percentile(longest, percentile)) if longest else 0.0
    return round(float(np.clip(p, *MIN_RUN_BOUNDS)), 3)


def calibrate(measurements: Sequence[TelemetryMeasurement], expert_ids: Sequence[str],
              percentile: float = 95.0, segment_seconds: float = 2.5,
              min_run_s: float | None = None) -> Thresholds:
    """Thresholds from the experts' measurements (see module docstring). ``min_run_s``:
    the shortest hesitation the measurements were made with (recorded as calibrated)."""
    episode: dict[str, MetricThreshold] = {}
    segment: dict[str, MetricThreshold] = {}
    floored: list[str] = []
    for name, m in METRICS.items():
        ep_vals = [meas.episode_values.get(name) for meas in measurements]
        seg_vals: list[float | None] = []
        for meas in measurements:
            seg_vals.extend(float(x) for x in meas.segment_values(name))
        for level, table, vals in (("episode", episode, ep_vals),
                                   ("segment", segment, seg_vals)):
            lv, why = _level(vals, percentile, m.threshold_floor[level],
                             m.spread_floor[level], m.median_margin)
            if lv is not None:
                table[name] = lv
            if why is not None:
                floored.append(f"{name}.{level}: {why}")
    return Thresholds(source="calibrated", percentile=percentile, experts=list(expert_ids),
                      n_experts=len(measurements), version=__version__,
                      segment_seconds=segment_seconds, static_min_run_s=min_run_s,
                      floored=floored, episode=episode, segment=segment)


def calibrate_episodes(episodes: Sequence[Episode], expert_ids: Sequence[str],
                       percentile: float = 95.0, segment_seconds: float = 2.5
                       ) -> Thresholds:
    """:func:`calibrate` from the expert episodes themselves: they are measured once to
    find the shortest hesitation (:func:`min_run_from`), and again with it when it is
    longer than the default, so the static fraction's thresholds use the same rule as
    the assessments they serve."""
    measurements = [measure(ep, segment_seconds) for ep in episodes]
    min_run = min_run_from(measurements, percentile) if measurements else MIN_RUN_BOUNDS[0]
    if min_run != MetricConfig.static_min_run_s:
        config = MetricConfig(static_min_run_s=min_run)
        measurements = [measure(ep, segment_seconds, config) for ep in episodes]
    return calibrate(measurements, expert_ids, percentile, segment_seconds, min_run)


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


def write_references(task_file: Path, primary: str | None, others: Sequence[str]) -> None:
    """Set the task file's ``[reference]``: ``episode = primary`` when given (the file
    names none yet), ``episodes = others``; everything else is kept. Atomic."""
    doc = _parse(task_file)
    if "reference" not in doc:
        doc.add("reference", tomlkit.table())
    ref = doc["reference"]
    if primary is not None:
        ref["episode"] = primary
    arr = tomlkit.array()
    arr.extend(others)
    ref["episodes"] = arr
    _replace(task_file, doc)


def _parse(task_file: Path) -> tomlkit.TOMLDocument:
    try:
        return tomlkit.parse(task_file.read_text(encoding="utf-8"))
    except (OSError, tomlkit.exceptions.TOMLKitError) as e:
        raise TaskFileError(task_file, f"cannot be updated ({e})") from None


def _replace(task_file: Path, doc: tomlkit.TOMLDocument) -> None:
    tmp = task_file.with_name(task_file.name + ".tmp")
    tmp.write_text(tomlkit.dumps(doc), encoding="utf-8")
    os.replace(tmp, task_file)


def write_thresholds(task_file: Path, thresholds: Thresholds) -> None:
    """Replace the ``[thresholds]`` table of the task file, keeping everything else
    (comments and formatting included). The file is replaced atomically."""
    doc = _parse(task_file)
    data = thresholds.model_dump(exclude_none=True)
    table = tomlkit.table()
    for key in ("source", "percentile", "experts", "n_experts", "version", "segment_seconds",
                "static_min_run_s"):
        if key in data:
            table.add(key, data[key])
    if data.get("floored"):
        floored = tomlkit.array()
        floored.extend(data["floored"])
        table.add("floored", floored.multiline(True))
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
    _replace(task_file, doc)
