"""Parquet columns to arrays (``lerobot_meta.matrix``) and an episode's rows of a shared
file (``lerobot_meta.episode_rows``): every layout pyarrow gives back, against the
rows as Python lists."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from dqaf_tui.sources.lerobot_meta import episode_rows, matrix

ROWS = [[0.5, 1.5, -2.0], [3.0, None, 4.25], None, [7.0, 8.0, 9.0], [1e-3, -0.0, 2.0]]


def expected(rows: list[list[float | None] | None], d: int) -> np.ndarray:
    """Row ``i`` of the matrix: the row's values, NaN for a null value or a null row."""
    return np.array([[np.nan if v is None else v for v in r] if r is not None
                     else [np.nan] * d for r in rows], dtype=np.float64)


def same(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("typ", [pa.list_(pa.float32(), 3), pa.list_(pa.float64()),
                                 pa.large_list(pa.float64()), pa.list_(pa.float32())])
@pytest.mark.parametrize("with_null_rows", [False, True])
def test_list_columns_whole_sliced_and_chunked(typ: pa.DataType, with_null_rows: bool
                                               ) -> None:
    rows = ROWS if with_null_rows else [r for r in ROWS if r is not None]
    arr = pa.array(rows, type=typ)
    ref = expected(rows, 3)
    if pa.types.is_float32(typ.value_type):
        ref = ref.astype(np.float32).astype(np.float64)
    assert same(matrix(arr, "x"), ref)
    assert same(matrix(arr.slice(1, 3), "x"), ref[1:4])  # offset into shared buffers
    chunked = pa.chunked_array([arr.slice(0, 2), arr.slice(2)])
    assert same(matrix(chunked, "x"), ref)
    width = 3 if pa.types.is_fixed_size_list(typ) else 0  # no row says how long
    assert matrix(arr.slice(0, 0), "x").shape == (0, width)


def test_rows_of_different_lengths_are_refused_with_or_without_nulls() -> None:
    for rows in ([[1.0, 2.0], [3.0]], [[1.0, 2.0], None, [3.0]]):
        with pytest.raises(ValueError, match="rows of different lengths"):
            matrix(pa.array(rows, type=pa.list_(pa.float64())), "action")


def test_numeric_and_other_columns() -> None:
    assert same(matrix(pa.array([1, None, 3], type=pa.int64()), "t"),
                np.array([[1.0], [np.nan], [3.0]]))
    with pytest.raises(ValueError, match="not a list of numbers"):
        matrix(pa.array(["a", "b"]), "action")


def test_episode_rows_of_a_file_shared_by_episodes(tmp_path: Path) -> None:
    """Contiguous runs are sliced, rows apart and null indices filtered: the same rows
    either way, in file order."""
    index = [3, 3, 5, 5, 5, 3, 7]
    path = tmp_path / "file-000.parquet"
    pq.write_table(pa.table({"episode_index": pa.array(index, pa.int64()),
                             "v": pa.array(range(len(index)), pa.int64())}), path)
    table = pq.ParquetFile(path).read()
    for ep in (3, 5, 7, 9):
        got = episode_rows(table, ep)
        assert got["v"].to_pylist() == [i for i, e in enumerate(index) if e == ep]
    assert episode_rows(table.slice(2, 3), 5).num_rows == 3  # all rows the episode's
    nulls = pa.table({"episode_index": pa.array([5, None, 5], pa.int64()),
                      "v": pa.array([0, 1, 2], pa.int64())})
    assert episode_rows(nulls, 5)["v"].to_pylist() == [0, 1, 2]  # no other episode
    mixed = pa.table({"episode_index": pa.array([5, None, 6], pa.int64()),
                      "v": pa.array([0, 1, 2], pa.int64())})
    assert episode_rows(mixed, 5)["v"].to_pylist() == [0]
