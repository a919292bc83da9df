"""Runs of any length in bounded memory and outputs a data scientist can
load: the flat metrics table, the streamed record (Parquet, CSV), the
trajectory as Arrow/pandas, the sweep's explicit schema."""

from __future__ import annotations

import math

import numpy as np
import pyarrow as pa
import pytest

import crane_mj as cm
from crane_mj.analysis import metrics as M

SHORT = ["sim.duration=3", "reference.x=2", "reference.y=1"]


@pytest.fixture(scope="module")
def short_result():
    return cm.simulate(cm.load_scenario(None, SHORT))


def test_metrics_table_is_flat_with_units_and_one_schema(short_result):
    table = short_result.metrics_table()
    nested = short_result.metrics
    assert table.column("part").to_pylist() == ["x", "y", "payload"]
    assert table.column_names == ["part", *M.TABLE_COLUMNS]
    rows = table.to_pylist()
    for row, part in zip(rows, ("x", "y")):
        for name in M.METRIC_NAMES:
            assert row[name] == nested[part][name], (part, name)
        assert all(row[n] is None for n in M.PAYLOAD_METRIC_NAMES)  # not the axis's
    for name in M.PAYLOAD_METRIC_NAMES:
        assert rows[2][name] == nested["payload"][name]
        assert rows[0][name] is None
    assert all(rows[2][n] is None for n in M.METRIC_NAMES)
    # Every column but part is float64, its unit in the field's metadata (as the text table's).
    for field in table.schema:
        if field.name == "part":
            continue
        assert field.type == pa.float64()
        assert field.metadata[b"unit"].decode() == M.column_unit(field.name)
    assert table.schema.field("settling_time").metadata[b"unit"] == b"s"
    assert table.schema.field("est_offset_rms_mm").metadata[b"unit"] == b"mm"
    # A run on sensors fills the est_ columns; the schemas are the same, so the tables concatenate.
    sensed = cm.simulate(cm.load_scenario(None, [*SHORT, "sensing.estimator=kalman"]))
    t2 = sensed.metrics_table()
    assert t2.schema == table.schema
    both = pa.concat_tables([table, t2])
    assert both.num_rows == 6
    est = sensed.metrics["estimation"]["y"]["angle_rms_deg"]
    assert t2.column("est_angle_rms_deg").to_pylist() == [sensed.metrics["estimation"]["x"]["angle_rms_deg"], est, None]
    assert table.column("est_angle_rms_deg").null_count == 3
