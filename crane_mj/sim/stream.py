"""Where a streamed run's samples go, block by block: a Parquet file, a CSV
file, the metrics computed on the fly (crane_mj.analysis.metrics_stream),
or several at once (:class:`Tee`).

A sink is what :class:`crane_mj.sim.loop.Recorder` hands each block's
recorded samples to: ``begin(names, plant, pivot)`` once (the columns, ``t``
not among them, the plant, the rope's pivot in m), ``write(t, columns)``
per block (times in s, {name: array} in the trajectory's units), and
``close()`` at the end of a completed run. A sink writes to the path it is
given: the caller names a temporary one and renames it once the run is
complete (crane_mj.io.atomic_path), so that a failed run leaves no file.
"""

from __future__ import annotations

import numpy as np

from .trajectory import UNITS, arrow_schema

#: Rows per Parquet row group: the sink holds up to this many samples
#: (x ~45 columns x 8 B = 6 MB) before it writes them.
ROW_GROUP = 16384


class ParquetSink:
    """The samples into a Parquet file (pyarrow.parquet.ParquetWriter), in
    row groups of :data:`ROW_GROUP` rows, with
    :func:`crane_mj.sim.trajectory.arrow_schema` (float64 columns, units in
    the field metadata): what :meth:`Trajectory.to_arrow` gives."""

    def __init__(self, path, rows: int = ROW_GROUP):
        self.path, self.rows = path, rows
        self.writer = self.schema = None
        self.pending, self.count = [], 0

    def begin(self, names, plant, pivot) -> None:
        import pyarrow.parquet as pq

        self.schema = arrow_schema(["t", *names], pivot)
        # No dictionary encoding: floats seldom repeat, and its per-column
        # dictionaries took 10 MB more of a 30 s run's peak (and made a larger file).
        self.writer = pq.ParquetWriter(self.path, self.schema, use_dictionary=False)

    def write(self, t, columns: dict) -> None:
        self.pending.append([t, *columns.values()])
        self.count += len(t)
        if self.count >= self.rows:
            self._flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if not self.pending:
            return
        arrays = [np.concatenate(parts) for parts in zip(*self.pending)]
        self.pending, self.count = [], 0
        self.writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema), row_group_size=len(arrays[0]))

    def close(self) -> None:
        if self.writer is not None:
            self._flush()
            self.writer.close()


class CsvSink:
    """The samples as CSV rows (``%.10g``, a header of names with their
    units), appended per block: the same text as ``crane-mj run --csv`` of
    an in-memory run."""

    def __init__(self, path):
        self.path, self.file = path, None

    def begin(self, names, plant, pivot) -> None:
        header = [f"{n} [{UNITS[n]}]" if UNITS.get(n) else n for n in ["t", *names]]
        self.file = open(self.path, "w", encoding="utf-8")  # noqa: SIM115 - closed in close()
        self.file.write(",".join(header) + "\n")

    def write(self, t, columns: dict) -> None:
        np.savetxt(self.file, np.column_stack([t, *columns.values()]), delimiter=",", fmt="%.10g")

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


class Tee:
    """Several sinks fed the same blocks, in order."""

    def __init__(self, *sinks):
        self.sinks = [s for s in sinks if s is not None]

    def begin(self, names, plant, pivot) -> None:
        for s in self.sinks:
            s.begin(names, plant, pivot)

    def write(self, t, columns: dict) -> None:
        for s in self.sinks:
            s.write(t, columns)

    def close(self) -> None:
        for s in self.sinks:
            s.close()


def read_parquet(path):
    """(t s, {name: array}, pivot m) of a Parquet file that
    :class:`ParquetSink` (or ``Trajectory.to_arrow``) wrote; the plant is
    not stored."""
    import json

    import pyarrow.parquet as pq

    table = pq.read_table(path)
    pivot = tuple(json.loads(table.schema.metadata[b"pivot"]))
    columns = {n: table.column(n).to_numpy() for n in table.column_names}
    return columns.pop("t"), columns, pivot


__all__ = ["CsvSink", "ParquetSink", "ROW_GROUP", "Tee", "read_parquet"]
