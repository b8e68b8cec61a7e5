"""LeRobot dataset metadata, and the mapping of recorded joint vectors onto robot profiles.

Metadata: the episode list (v2.1 ``meta/episodes.jsonl``, v3.0
``meta/episodes/*/*.parquet`` with per-episode data file and video spans), the task
list (``meta/tasks.jsonl`` / ``meta/tasks.parquet``), and column conversion
(:func:`matrix`). The ``features[k].names`` field of ``meta/info.json`` comes in three
shapes, a list, a nested list ``[[...]]`` (Unitree G1 conversions) or
``{"motors": [...]}``; :func:`feature_names` flattens all of them.

Joint mapping (shared with the MCAP reader): :func:`map_joints` chooses the profile a
vector of named values belongs to and says, for every profile column, which source
column feeds it. The rules, in order:

1. Names given and every joint of a G1 profile found among them (compared after
   :func:`normalize_joint_name`, so ``kLeftShoulderPitch``, ``LeftShoulderPitch`` and
   ``left_shoulder_pitch_joint`` are the same joint): the G1 profile with the most
   joints wins (``robot_hint`` restricts the choice to that profile). Extra source
   names are ignored, with a warning.
2. Otherwise a G1 robot (the hint, or ``robot_type`` mentioning G1) whose vector has the
   length of a G1 conversion (Dex3 28, Inspire/BrainCo 26, Dex1 16, no hands 14): the
   columns are taken in the conversion's order ``left_arm, right_arm, left_ee,
   right_ee``; 26 values are Inspire unless the hint or ``robot_type`` says BrainCo.
3. Otherwise a generic profile built from the names (``generic_profile``), limits unknown,
   with a warning that saturation needs calibration.
"""

from __future__ import annotations

import functools
import json
import os
import re
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dqaf_tui.robots import (
    EE_LENGTH,
    PROFILES,
    HandType,
    RobotProfile,
    g1_profile,
    generic_profile,
    get_profile,
)

_V21_DATA = "data/chunk-{episode_chunk:03d}/episode_{episode_index:06d}.parquet"
_V21_VIDEO = "videos/chunk-{episode_chunk:03d}/{video_key}/episode_{episode_index:06d}.mp4"
_V30_DATA = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
_V30_VIDEO = "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4"
#: The fields the reader fills in a v2.1 / v3.0 ``data_path`` (``video_path``: and
#: ``video_key``).
_V21_FIELDS = frozenset({"episode_chunk", "episode_index"})
_V30_FIELDS = frozenset({"chunk_index", "file_index"})

#: G1 profiles tried by name, most joints first (Inspire and BrainCo names differ).
_G1_ORDER = ("g1_dex3", "g1_inspire", "g1_brainco", "g1_dex1", "g1_nohand")


def feature_names(feature: Any) -> list[str] | None:
    """The joint names of one ``info.json`` feature, whatever their shape, or None."""
    if not isinstance(feature, dict):
        return None
    names = feature.get("names")
    if isinstance(names, dict):
        for key in ("motors", "joints", "axes"):
            if isinstance(names.get(key), list):
                names = names[key]
                break
        else:
            lists = [v for v in names.values() if isinstance(v, list)]
            names = lists[0] if len(lists) == 1 else None
    if isinstance(names, list) and len(names) == 1 and isinstance(names[0], list):
        names = names[0]
    if isinstance(names, list) and names and all(isinstance(n, str) for n in names):
        return list(names)
    return None


@functools.lru_cache(maxsize=4096)
def normalize_joint_name(name: str) -> str:
    """A spelling-insensitive key: ``kLeftShoulderPitch`` == ``left_shoulder_pitch_joint``.

    Drops a leading ``k`` before a capital (Unitree's enum style), a ``_joint``
    suffix, underscores, dashes and case. Cached: a dataset repeats the same few
    dozen names in every episode.
    """
    s = name.strip()
    if len(s) > 1 and s[0] == "k" and s[1].isupper():
        s = s[1:]
    s = re.sub(r"[_\-\s]?joint$", "", s, flags=re.IGNORECASE)
    return re.sub(r"[_\-\s./]", "", s).lower()


@dataclass
class JointMapping:
    """Profile chosen for a source vector, and ``columns[j]`` = the source index feeding
    profile column ``j`` (-1 when the source lacks it)."""

    profile: RobotProfile
    columns: np.ndarray
    warnings: list[str] = field(default_factory=list)

    def apply(self, values: np.ndarray) -> np.ndarray:
        """(N, D_source) values -> (N, profile.dim) float64, NaN where unmapped."""
        values = np.asarray(values, dtype=np.float64)
        out = np.full((values.shape[0], self.profile.dim), np.nan)
        ok = self.columns >= 0
        out[:, ok] = values[:, self.columns[ok]]
        return out


def _by_name(profile: RobotProfile, index: dict[str, int]) -> np.ndarray:
    return np.array([index.get(normalize_joint_name(n), -1) for n in profile.joint_names],
                    dtype=np.intp)


def name_index(names: Sequence[str]) -> dict[str, int]:
    """Normalized name -> first position in ``names``."""
    out: dict[str, int] = {}
    for i, n in enumerate(names):
        out.setdefault(normalize_joint_name(n), i)
    return out


def columns_for(profile: RobotProfile, names: Sequence[str]) -> np.ndarray:
    """Source index of each profile joint in ``names`` (-1 where absent)."""
    return _by_name(profile, name_index(names))


def _g1_by_length(dim: int, hint: str | None, robot_type: str) -> RobotProfile | None:
    if hint is not None:
        prof = get_profile(hint)
        return prof if prof.dim == dim else None
    if "g1" not in robot_type.lower():
        return None
    if dim == 26 and "brainco" in robot_type.lower():
        return g1_profile(HandType.BRAINCO)
    by_dim = {14 + 2 * n: h for h, n in EE_LENGTH.items() if h is not HandType.BRAINCO}
    hand = by_dim.get(dim)
    return g1_profile(hand) if hand is not None else None


def map_joints(names: Sequence[str] | None, dim: int, robot_hint: str | None = None,
               robot_type: str | None = None, what: str = "observation.state",
               ) -> JointMapping:
    """Choose the profile of a ``dim``-long vector named ``names`` (see module docstring).

    Raises ValueError when ``robot_hint`` names a profile that neither the names nor
    the vector length fit.
    """
    if names is not None and len(names) != dim:
        names = None  # names that do not describe the vector are no names at all
    robot_type = robot_type or ""
    candidates = [robot_hint] if robot_hint else list(_G1_ORDER)
    if names:
        index = name_index(names)
        best: JointMapping | None = None
        for pname in candidates:
            prof = PROFILES[pname] if pname in PROFILES else get_profile(pname)
            cols = _by_name(prof, index)
            if (cols >= 0).all() and (best is None or prof.dim > best.profile.dim):
                best = JointMapping(prof, cols)
        if best is not None:
            unused = [n for i, n in enumerate(names) if i not in set(best.columns.tolist())]
            if unused:
                shown = ", ".join(unused[:6]) + (", ..." if len(unused) > 6 else "")
                best.warnings.append(f"{what}: {len(unused)} joints outside profile "
                                     f"{best.profile.name} ignored ({shown})")
            return best
    g1 = _g1_by_length(dim, robot_hint, robot_type)
    if g1 is not None:
        m = JointMapping(g1, np.arange(dim, dtype=np.intp))
        if names:
            m.warnings.append(f"{what}: joint names not recognised; {dim} values taken in "
                              f"the G1 conversion order of {g1.name}")
        if robot_hint is None and g1.hand is HandType.INSPIRE \
                and "inspire" not in robot_type.lower():
            m.warnings.append("6 hand values per side: Inspire assumed (set robot = "
                              "\"g1_brainco\" in the task file for BrainCo hands)")
        return m
    if robot_hint is not None:
        raise ValueError(f"robot {robot_hint!r} has {get_profile(robot_hint).dim} joints; "
                         f"{what} has {dim} values whose names do not match it")
    joint_names = list(names) if names else [f"joint_{i}" for i in range(dim)]
    label = robot_type or "unknown robot"
    prof = generic_profile(robot_type or "generic", joint_names)
    used: set[int] = set()
    order: list[int] = []
    for n in prof.joint_names:  # generic_profile regroups arm and hand joints
        i = next(k for k, x in enumerate(joint_names) if x == n and k not in used)
        used.add(i)
        order.append(i)
    m = JointMapping(prof, np.array(order, dtype=np.intp))
    m.warnings.append(f"{label!r} has no built-in profile: generic profile from "
                      f"{'the recorded joint names' if names else 'unnamed columns'} "
                      "(position limits unknown, so action saturation needs calibration)")
    return m


# --- dataset metadata ---------------------------------------------------------------

@dataclass
class EpisodeMeta:
    """Where one episode lives: its data file and, per video key, (file, from, to)."""

    index: int
    length: int | None
    tasks: list[str]
    data_file: Path
    videos: dict[str, tuple[Path, float, float | None]] = field(default_factory=dict)


# --- path templates ------------------------------------------------------------------

#: The fields a ``data_path`` / ``video_path`` template may name (LeRobot v2.1:
#: ``episode_chunk``, ``episode_index``; v3.0: ``chunk_index``, ``file_index``; both:
#: ``video_key`` in ``video_path``).
TEMPLATE_FIELDS = frozenset({"episode_chunk", "episode_index", "video_key", "chunk_index",
                             "file_index"})
#: Widest integer format a template may ask for (``{episode_index:06d}`` is 6).
MAX_TEMPLATE_WIDTH = 20
_INT_FORMAT = re.compile(r"0?([1-9][0-9]?)?d")


class TemplateError(ValueError):
    """A path template of ``meta/info.json`` this reader refuses; the message says why."""


def _shown(text: str) -> str:
    return repr(text if len(text) <= 60 else text[:57] + "...")


def check_template(template: object, key: str, fields: frozenset[str]) -> str:
    """``template`` (the ``key`` of ``meta/info.json``) when this reader fills it, else
    :class:`TemplateError`.

    Accepted: a string without NUL whose replacement fields are each one of ``fields``
    (those the reader supplies for this template, a subset of :data:`TEMPLATE_FIELDS`)
    by plain name, no conversion (``!r``), attribute or index (``.x``, ``[0]``); an
    integer field's format empty or ``[0][width]d`` with ``width <= 20`` (``03d``,
    ``06d``), ``video_key``'s empty; and filled, a relative path that stays inside the
    dataset folder (:func:`fill`). So a template can neither open a file outside the
    dataset, nor reach into Python objects, nor ask for a gigantic string."""
    import string

    if not isinstance(template, str):
        raise TemplateError(f"{key} is not a string")
    if "\x00" in template:
        raise TemplateError(f"{key} {_shown(template)} holds a NUL character")
    try:
        parts = list(string.Formatter().parse(template))
    except ValueError as e:
        raise TemplateError(f"{key} {_shown(template)} is not a path template ({e})") \
            from None
    for _, name, spec, conversion in parts:
        if name is None:
            continue
        if name not in fields:
            allowed = ", ".join(sorted(fields))
            raise TemplateError(f"{key} {_shown(template)} names {_shown(name)}: a field "
                                f"of it must be one of {allowed}")
        if conversion is not None:
            raise TemplateError(f"{key} {_shown(template)} converts field {name!r} "
                                f"(!{conversion}): only plain fields are allowed")
        if name == "video_key":
            if spec:
                raise TemplateError(f"{key} {_shown(template)} formats video_key "
                                    f"({_shown(spec)}): it takes no format")
            continue
        m = _INT_FORMAT.fullmatch(spec) if spec else None
        if spec and (m is None or int(m.group(1) or 0) > MAX_TEMPLATE_WIDTH):
            raise TemplateError(f"{key} {_shown(template)} formats {name} as {_shown(spec)}: "
                                f"only integer formats such as 03d or 06d (width at most "
                                f"{MAX_TEMPLATE_WIDTH}) are allowed")
    sample = {f: ("video_key" if f == "video_key" else 0) for f in fields}
    fill(template, key, **sample)
    return template


def fill(template: str, key: str, **values: Any) -> str:
    """``template`` (checked by :func:`check_template`) filled with ``values``: a path
    relative to the dataset folder. :class:`TemplateError` when the filled path is
    absolute or leaves the folder (``..``), e.g. through a ``video_key`` holding
    ``../``."""
    try:
        path = template.format(**values)
    except (KeyError, IndexError, ValueError) as e:
        raise TemplateError(f"{key} {_shown(template)} cannot be filled ({e})") from None
    norm = os.path.normpath(path)
    if os.path.isabs(path) or norm == ".." or norm.startswith(".." + os.sep) or norm == ".":
        raise TemplateError(f"{key} {_shown(template)} gives {_shown(path)}, which is not a "
                            f"path inside the dataset folder")
    return path


def _jsonl(path: Path) -> Iterator[dict[str, Any]]:
    """The JSON objects of a JSON-lines file; blank or malformed lines are skipped."""
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            rec = json.loads(line) if line.strip() else None
        except json.JSONDecodeError:
            continue
        if isinstance(rec, dict):
            yield rec


def read_tasks(root: Path) -> dict[int, str]:
    """``task_index -> task text`` from ``meta/tasks.jsonl`` or ``meta/tasks.parquet``
    (whose text is the ``task`` column or the pandas index column); {} if neither."""
    jl, pq_path = root / "meta" / "tasks.jsonl", root / "meta" / "tasks.parquet"
    if jl.is_file():
        return {r["task_index"]: r["task"] for r in _jsonl(jl)
                if isinstance(r.get("task_index"), int) and isinstance(r.get("task"), str)}
    if not pq_path.is_file():
        return {}
    import pyarrow.parquet as pq

    with pq.ParquetFile(pq_path) as pf:
        cols = pf.read(use_threads=False).to_pydict()
    text = next((c for c in ("task", "__index_level_0__") if c in cols), None) or next(
        (c for c, v in cols.items() if c != "task_index" and v and isinstance(v[0], str)), None)
    if text is None or "task_index" not in cols:
        return {}
    return {int(i): str(s) for i, s in zip(cols["task_index"], cols[text], strict=True)}


def read_v2_episodes(root: Path, info: dict[str, Any], video_keys: list[str],
                     ) -> list[EpisodeMeta]:
    """v2.x: ``meta/episodes.jsonl`` (or, without it, the episode files present)."""
    data_tpl = check_template(info.get("data_path") or _V21_DATA, "data_path", _V21_FIELDS)
    video_tpl = check_template(info.get("video_path") or _V21_VIDEO, "video_path",
                               _V21_FIELDS | {"video_key"})
    chunks = int(info.get("chunks_size") or 1000)
    jl = root / "meta" / "episodes.jsonl"
    if jl.is_file():
        records = [r for r in _jsonl(jl) if isinstance(r.get("episode_index"), int)]
    else:
        found = (re.fullmatch(r"episode_(\d+)\.parquet", p.name)
                 for p in (root / "data").glob("*/episode_*.parquet"))
        records = [{"episode_index": int(m.group(1))} for m in found if m]
    out = []
    for r in sorted(records, key=lambda r: r["episode_index"]):
        i = r["episode_index"]
        keys = {"episode_chunk": i // chunks, "episode_index": i}
        tasks = [t for t in r.get("tasks") or [] if isinstance(t, str)]
        length = r.get("length") if isinstance(r.get("length"), int) else None
        videos: dict[str, tuple[Path, float, float | None]] = {
            k: (root / fill(video_tpl, "video_path", video_key=k, **keys), 0.0, None)
            for k in video_keys}
        out.append(EpisodeMeta(i, length, tasks, root / fill(data_tpl, "data_path", **keys),
                               videos))
    return out


def read_v3_episodes(root: Path, info: dict[str, Any], video_keys: list[str],
                     ) -> list[EpisodeMeta]:
    """v3.x: ``meta/episodes/*/*.parquet`` rows (data file, video file and span)."""
    import pyarrow.parquet as pq

    files = sorted((root / "meta" / "episodes").glob("*/*.parquet"))
    if not files:
        raise FileNotFoundError("meta/episodes holds no episode list")
    data_tpl = check_template(info.get("data_path") or _V30_DATA, "data_path", _V30_FIELDS)
    video_tpl = check_template(info.get("video_path") or _V30_VIDEO, "video_path",
                               _V30_FIELDS | {"video_key"})
    wanted = ["episode_index", "tasks", "length", "data/chunk_index", "data/file_index"]
    for k in video_keys:
        wanted += [f"videos/{k}/{c}" for c in ("chunk_index", "file_index", "from_timestamp",
                                               "to_timestamp")]
    out = []
    for f in files:
        with pq.ParquetFile(f) as pf:
            names = set(pf.schema_arrow.names)
            cols = pf.read(columns=[c for c in wanted if c in names],
                           use_threads=False).to_pylist()
        for row in cols:
            data = fill(data_tpl, "data_path", chunk_index=row.get("data/chunk_index") or 0,
                        file_index=row.get("data/file_index") or 0)
            videos: dict[str, tuple[Path, float, float | None]] = {}
            for k in video_keys:
                c, fi = row.get(f"videos/{k}/chunk_index"), row.get(f"videos/{k}/file_index")
                if c is None or fi is None:
                    continue
                to = row.get(f"videos/{k}/to_timestamp")
                videos[k] = (root / fill(video_tpl, "video_path", video_key=k, chunk_index=c,
                                         file_index=fi),
                             float(row.get(f"videos/{k}/from_timestamp") or 0.0),
                             None if to is None else float(to))
            length = row.get("length")
            out.append(EpisodeMeta(int(row["episode_index"]),
                                   int(length) if length is not None else None,
                                   [t for t in row.get("tasks") or [] if isinstance(t, str)],
                                   root / data, videos))
    return sorted(out, key=lambda e: e.index)


def episode_rows(table: Any, index: int) -> Any:
    """The rows of ``table`` whose ``episode_index`` is ``index`` (all of them when
    every row has it), in file order.

    The usual cases take no pyarrow compute kernel (its module alone costs a tenth of a
    second to load): every row the episode's, or the episode's rows one contiguous run
    (a zero-copy slice). Other cases (nulls in the column, rows of the episode apart)
    filter with ``pyarrow.compute``, which drops rows whose index is null."""
    col = table["episode_index"]
    if col.null_count == 0:
        mask = col.to_numpy() == index
        if mask.all():
            return table
        rows = np.flatnonzero(mask)
        if len(rows) == 0:
            return table.slice(0, 0)
        if rows[-1] - rows[0] + 1 == len(rows):
            return table.slice(int(rows[0]), len(rows))
    import pyarrow.compute as pc

    if not pc.any(pc.not_equal(col, index)).as_py():
        return table
    return table.filter(pc.equal(col, index))


def matrix(col: Any, name: str) -> np.ndarray:
    """(N, D) float64 from a list / fixed-size-list / numeric column; null rows -> NaN.
    ValueError for rows of different lengths or a non-numeric column.

    A list column without null rows is read from its offsets and values buffers (no
    compute kernel: module docstring of :func:`episode_rows`); with null rows, through
    ``pyarrow.compute``. Both give the same matrix."""
    import pyarrow as pa

    arr = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    n, typ = len(arr), arr.type
    if pa.types.is_fixed_size_list(typ) or pa.types.is_list(typ) or \
            pa.types.is_large_list(typ):
        if arr.null_count == 0:
            return _dense_lists(arr, n, name)
        return _lists_with_nulls(arr, n, name)
    if pa.types.is_integer(typ) or pa.types.is_floating(typ) or pa.types.is_boolean(typ):
        return arr.to_numpy(zero_copy_only=False).astype(np.float64).reshape(n, 1)
    raise ValueError(f"column '{name}' has type {typ}, not a list of numbers")


def _check_dims(dims: np.ndarray, name: str) -> None:
    if len(dims) > 1:
        raise ValueError(f"column '{name}' has rows of different lengths "
                         f"({', '.join(str(int(d)) for d in dims[:4])})")


def _dense_lists(arr: Any, n: int, name: str) -> np.ndarray:
    """:func:`matrix` of a list array without null rows: row ``i`` holds the values
    ``offsets[i]:offsets[i+1]`` (fixed size ``d``: ``(offset+i)*d`` on) of ``values``."""
    import pyarrow as pa

    if pa.types.is_fixed_size_list(arr.type):
        d = int(arr.type.list_size)
        values = arr.values.slice(arr.offset * d, n * d)
    else:
        offsets = arr.offsets.to_numpy()
        dims = np.unique(np.diff(offsets).astype(np.float64))
        _check_dims(dims, name)
        d = int(dims[0]) if len(dims) else 0
        values = arr.values.slice(int(offsets[0]), int(offsets[-1] - offsets[0]))
    return values.to_numpy(zero_copy_only=False).astype(np.float64).reshape(n, d)


def _lists_with_nulls(arr: Any, n: int, name: str) -> np.ndarray:
    """:func:`matrix` of a list array with null rows (NaN rows)."""
    import pyarrow.compute as pc

    valid = np.asarray(arr.is_valid().to_numpy(zero_copy_only=False), dtype=bool)
    lengths = pc.list_value_length(arr).to_numpy(zero_copy_only=False)
    dims = np.unique(np.asarray(lengths, dtype=np.float64)[valid])
    _check_dims(dims, name)
    d = int(dims[0]) if len(dims) else int(getattr(arr.type, "list_size", 0))
    values = pc.list_flatten(arr).to_numpy(zero_copy_only=False).astype(np.float64)
    out = np.full((n, d), np.nan)
    out[valid] = values.reshape(int(valid.sum()), d)
    return out
