"""Writing numeric tables (flight.csv, samples.csv) fast: Arrow's CSV writer over zero-copy columns.

Values are written as the shortest text that reads back to the same float64 (an exact round trip, unlike a
fixed %.8g), with an optional Parquet twin for tools that read it (speed: docs/notes/measurements.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _table(names: list[str], data: np.ndarray):
    import pyarrow as pa

    data = np.asarray(data, dtype=np.float64)
    if data.ndim != 2 or data.shape[1] != len(names):
        raise ValueError(f"table of shape {data.shape} for {len(names)} column names")
    # from_buffers: no pandas import and no copy beyond making each column contiguous
    cols = [np.ascontiguousarray(data[:, j]) for j in range(data.shape[1])]
    arrays = [pa.Array.from_buffers(pa.float64(), len(c), [None, pa.py_buffer(c)]) for c in cols]
    return pa.Table.from_arrays(arrays, names=list(names))


def write_csv(path: Path, names: list[str], data: np.ndarray) -> None:
    """data (n, k) float as CSV with a header of the k names; exact round-trip values."""
    import pyarrow.csv as pc

    pc.write_csv(_table(names, data), str(path), pc.WriteOptions(quoting_style="none", quoting_header="none"))
