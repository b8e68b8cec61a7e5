"""Columns of one local Parquet file, read by pyarrow's Parquet reader itself.

:func:`read_columns` gives the table ``pyarrow.parquet.ParquetFile(path,
pre_buffer=...).read(columns=..., use_threads=False)`` gives, for the columns asked for
that the file has: the same reader (``pyarrow._parquet.ParquetReader``) with the same
options, the same column selection (a name selects every leaf column under it, as
``ParquetFile`` selects nested fields by prefix), the same errors. What it saves is the
import of ``pyarrow.parquet``, which loads pyarrow's filesystem layer (S3, GCS, HDFS,
Azure, TLS) to open a local file: half of that module's import time (about 35 of 70 ms
of CPU at each start of a command that reads a LeRobot episode). The file is opened as
an ``OSFile``, the local file class ``ParquetFile`` opens too; a path that is not a
regular file should be refused before (the callers check ``is_file()``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any


def read_columns(path: Path, wanted: Sequence[str], *, pre_buffer: bool = False) -> Any:
    """The pyarrow table of the columns of ``wanted`` that ``path`` has, in the order of
    ``wanted``, read in this thread (module docstring). Raises what pyarrow raises
    (``OSError``, ``pyarrow.ArrowInvalid``, a ``ValueError``)."""
    from pyarrow._parquet import ParquetReader

    reader = ParquetReader()
    reader.open(str(path), pre_buffer=pre_buffer, arrow_extensions_enabled=True)
    try:
        names = set(reader.schema_arrow.names)
        by_prefix = _leaf_columns_by_prefix(reader.column_paths)
        indices = [i for name in wanted if name in names for i in by_prefix.get(name, [])]
        return reader.read_all(column_indices=indices, use_threads=False)
    finally:
        reader.close()


def _leaf_columns_by_prefix(paths: Sequence[Sequence[str]]) -> dict[str, list[int]]:
    """Each dotted prefix of the leaf column paths (``a``, ``a.list``, ``a.list.element``)
    and the indices of the leaf columns under it, as ``ParquetFile`` builds them."""
    out: dict[str, list[int]] = {}
    for i, path in enumerate(paths):
        key = path[0]
        out.setdefault(key, []).append(i)
        for part in path[1:]:
            key = f"{key}.{part}"
            out.setdefault(key, []).append(i)
    return out
