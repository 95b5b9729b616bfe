"""laneintent.data.windows.io: window files in both layouts, and the WindowSet view of windows."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from laneintent.data.schema import (
    window_schema,
)
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.features import build_windows
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.data.windows.io import (
    WindowWriter,
    load_window_set,
    read_windows,
    window_set_from_tables,
)
from laneintent.errors import DataError
from tests.data.windows.helpers import (
    ALL_WINDOWS,
    GEOMETRY,
    scene,
    vehicle,
)

# ---------------------------------------------------------------------------------------------
# Window files


def test_window_file_round_trip_in_both_layouts(tmp_path) -> None:
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)),
                  *[vehicle(vid, range(200), 4, y0=180.0 + 10 * vid) for vid in range(2, 10)])
    for layout in ("binary", "columns"):
        config = replace(ALL_WINDOWS, feature_layout=layout)
        rec = extract_windows(table, GEOMETRY, config, 0)
        path = tmp_path / f"{layout}.parquet"
        with WindowWriter(path, config.steps, "zstd", layout) as writer:
            for part in rec.tables(64, workers=2):
                writer.write(part)
        data = read_windows(path)
        assert pq.read_schema(path).names == window_schema(20, layout).names
        index = TrajectoryIndex(table, GEOMETRY)
        expected = build_windows(index, data.meta["vehicle_id"].to_numpy(),
                                 data.meta["frame"].to_numpy(), config)
        np.testing.assert_array_equal(data.features, expected.features)
        np.testing.assert_array_equal(data.static, expected.static.astype(np.float32))
        np.testing.assert_array_equal(data.labels, rec.labelled.label_code)
        assert data.features.shape == (len(rec), 20, 36)
    test_only = read_windows(tmp_path / "binary.parquet", filters=[("split", "=", "test")])
    assert set(test_only.meta["split"].to_pylist()) == {"test"}


def test_read_windows_rejects_other_files(tmp_path) -> None:
    pq.write_table(pa.table({"a": [1]}), tmp_path / "x.parquet")
    with pytest.raises(DataError, match="not a window table"):
        read_windows(tmp_path / "x.parquet")
    with pytest.raises(DataError, match="not found"):
        read_windows(tmp_path / "missing.parquet")


def test_a_recording_without_windows_gives_an_empty_file(tmp_path) -> None:
    table = scene(vehicle(1, range(30), 2), vehicle(2, range(35), 3))  # tracks < 4 s
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    assert len(rec) == 0 and rec.report["windows"] == {"LCL": 0, "LK": 0, "LCR": 0}
    path = tmp_path / "empty.parquet"
    with WindowWriter(path, 20) as writer:
        for part in rec.tables(100):
            writer.write(part)
    data = read_windows(path)
    assert data.features.shape == (0, 20, 36) and data.static.shape == (0, 7)


# ---------------------------------------------------------------------------------------------
# The WindowSet view


@pytest.mark.parametrize("layout", ["binary", "columns"])
def test_window_set_from_tables_equals_the_file_round_trip(tmp_path, layout: str) -> None:
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)),
                  *[vehicle(vid, range(200), 4, y0=180.0 + 10 * vid) for vid in range(2, 6)])
    config = replace(ALL_WINDOWS, feature_layout=layout)
    rec = extract_windows(table, GEOMETRY, config, 0)
    path = tmp_path / "windows.parquet"
    with WindowWriter(path, config.steps, "zstd", layout) as writer:
        for part in rec.tables(64):
            writer.write(part)
    from_file = load_window_set([path], None)
    in_memory = window_set_from_tables(rec.tables(64), rec.schema)
    for name in ("sequences", "static", "labels", "ttlc", "vehicles", "sites", "frames"):
        got, expected = getattr(in_memory, name), getattr(from_file, name)
        assert got.dtype == expected.dtype and got.shape == expected.shape, name
        np.testing.assert_array_equal(got, expected, err_msg=name)
    assert in_memory.vehicles[0] == "us101/0750am-0805am/1"


def test_window_set_from_tables_without_windows_is_a_data_error() -> None:
    table = scene(vehicle(1, range(30), 2))  # a track shorter than one history
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    with pytest.raises(DataError, match="no windows in us101/0750am-0805am"):
        window_set_from_tables(rec.tables(100), rec.schema, "us101/0750am-0805am")
