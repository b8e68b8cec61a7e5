"""``parquet_columns.read_columns`` gives what ``pyarrow.parquet.ParquetFile(...).read``
gives: the same table for real and written files (nested, variable-length, struct,
dictionary and extension columns; columns missing), the same error for broken ones."""

from __future__ import annotations

import random
from collections.abc import Callable
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dqaf_tui.sources.parquet_columns import read_columns

WANTED = ("observation.state", "action", "timestamp", "frame_index", "episode_index",
          "task_index")


def _reference(path: Path, wanted: tuple[str, ...], pre_buffer: bool) -> pa.Table:
    with pq.ParquetFile(path, pre_buffer=pre_buffer) as pf:
        names = set(pf.schema_arrow.names)
        return pf.read(columns=[c for c in wanted if c in names], use_threads=False)


def _same(path: Path, wanted: tuple[str, ...], pre_buffer: bool = False) -> pa.Table:
    got = read_columns(path, wanted, pre_buffer=pre_buffer)
    ref = _reference(path, wanted, pre_buffer)
    assert got.schema.equals(ref.schema, check_metadata=True), (got.schema, ref.schema)
    assert got.equals(ref), path
    return got


@pytest.mark.realdata
def test_every_real_episode_file_reads_the_same(real_data_dir: Path) -> None:
    files = sorted((real_data_dir / "data").rglob("*.parquet"))
    assert len(files) == 12
    for f in files:
        got = _same(f, WANTED)
        assert got.column_names == list(WANTED) and got.num_rows > 100
        _same(f, ("action", "timestamp", "no_such_column"), pre_buffer=True)


def _written(tmp_path: Path) -> Path:
    n = 7
    table = pa.table({
        "observation.state": pa.array([[float(i), i + 0.5] for i in range(n)],
                                      pa.list_(pa.float32())),
        "action": pa.array([[float(j) for j in range(i % 3)] for i in range(n)],
                           pa.list_(pa.float64())),
        "fixed": pa.array([[i, i] for i in range(n)], pa.list_(pa.int64(), 2)),
        "pose": pa.array([{"x": float(i), "y": {"z": i}} for i in range(n)]),
        "name": pa.array([f"t{i % 2}" for i in range(n)]).dictionary_encode(),
        "id": pa.array([bytes([i]) * 16 for i in range(n)], pa.uuid()),
        "timestamp": pa.array([i / 30 for i in range(n)], pa.float32()),
    })
    path = tmp_path / "written.parquet"
    pq.write_table(table, path, row_group_size=3)
    # without pyarrow's schema stored, the types come from the Parquet logical types
    pq.write_table(table, tmp_path / "bare.parquet", row_group_size=3, store_schema=False)
    return path


def test_nested_struct_dictionary_and_extension_columns_read_the_same(tmp_path: Path,
                                                                      ) -> None:
    path = _written(tmp_path)
    every = tuple(pq.read_schema(path).names)
    assert _same(path, every).column_names == list(every)
    assert _same(path, ("timestamp", "pose", "missing")).column_names == ["timestamp", "pose"]
    assert _same(path, ("id",)).schema.field("id").type == pa.uuid()
    assert _same(path, ()).num_columns == 0
    for pre_buffer in (False, True):
        _same(path, ("fixed", "observation.state", "name"), pre_buffer)
    bare = tmp_path / "bare.parquet"
    assert _same(bare, every).schema.field("id").type == pa.uuid()  # a logical type


def _outcome(fn: Callable[..., object], *args: object, **kwargs: object) -> str:
    try:
        fn(*args, **kwargs)
    except Exception as e:
        return f"{type(e).__name__}: {e}"
    return "read"


def test_broken_files_raise_what_parquetfile_raises(tmp_path: Path) -> None:
    good = _written(tmp_path).read_bytes()
    rnd = random.Random(3)
    broken = {
        "empty": b"",
        "garbage": bytes(rnd.randrange(256) for _ in range(2000)),
        "half": good[: len(good) // 2],
        "no_tail": good[:-10],
        "footer_zeroed": good[:-200] + bytes(192) + good[-8:],
        "pages_zeroed": good[:4] + bytes(400) + good[404:],
    }
    seen = set()
    for name, data in broken.items():
        path = tmp_path / f"{name}.parquet"
        path.write_bytes(data)
        for pre_buffer in (False, True):
            ours = _outcome(read_columns, path, (*WANTED, "pose"), pre_buffer=pre_buffer)
            ref = _outcome(_reference, path, (*WANTED, "pose"), pre_buffer)
            assert ours == ref, name
            seen.add(ours.split(":")[0])
    assert seen >= {"ArrowInvalid"}, seen
