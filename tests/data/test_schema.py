import numpy as np
import pyarrow as pa
import pytest

from laneintent.data.schema import TRAJECTORY_SCHEMA, validate_trajectories
from laneintent.errors import DataError
from tests.conftest import make_trajectories

LANES = range(1, 9)


def two_vehicles() -> pa.Table:
    return make_trajectories({"vehicle_id": [1, 1, 1, 2, 2], "frame": [1, 2, 3, 2, 3],
                              "lane_id": [1, 1, 2, 5, 6]})


def test_valid_table_passes_and_is_cast_to_schema() -> None:
    table = two_vehicles().cast(pa.schema([f.with_type(pa.float64()) if f.name == "length"
                                           else f for f in TRAJECTORY_SCHEMA]))
    out = validate_trajectories(table, "x.parquet", LANES)
    assert out.schema == TRAJECTORY_SCHEMA
    assert out.column("length").to_pylist() == pytest.approx([4.5] * 5)


def _replace(table: pa.Table, name: str, values: list) -> pa.Table:
    index = table.schema.get_field_index(name)
    return table.set_column(index, name, pa.array(values, type=table.schema.field(name).type))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda t: t.drop_columns(["lane_id"]), "x.parquet, column 'lane_id': missing column"),
        (lambda t: t.append_column("speed_kmh", pa.array([1.0] * 5)),
         "column 'speed_kmh': unexpected column"),
        (lambda t: _replace(t, "lane_id", [1, 1, 9, 5, 6]),
         "x.parquet, row 2, column 'lane_id': unknown lane id 9"),
        (lambda t: _replace(t, "v_class", [2, 2, 2, 4, 2]),
         "row 3, column 'v_class': unknown vehicle class 4"),
        (lambda t: _replace(t, "local_x", [1.0, np.nan, 1.0, 1.0, 1.0]),
         "row 1, column 'local_x': not a finite number (nan)"),
        (lambda t: _replace(t, "frame", [1, 2, 2, 2, 3]),
         "row 2, column 'frame': duplicate row for vehicle 1 frame 2"),
        (lambda t: _replace(t, "frame", [1, 3, 2, 2, 3]),
         "row 2, column 'frame': rows are not sorted"),
        (lambda t: _replace(t, "vehicle_id", [1, 1, 1, 0, 0]),
         "row 3, column 'vehicle_id': rows are not sorted"),
        (lambda t: t.slice(0, 0), "x.parquet: table has no rows"),
        (lambda t: _replace(t, "recording", ["a", "a", "a", "b", "b"]),
         "column 'recording': one site and recording per table expected"),
    ],
)
def test_bad_tables_name_file_row_and_column(mutate, message: str) -> None:
    with pytest.raises(DataError) as info:
        validate_trajectories(mutate(two_vehicles()), "x.parquet", LANES)
    assert message in str(info.value)


def test_nulls_are_reported_with_row() -> None:
    table = two_vehicles()
    index = table.schema.get_field_index("speed")
    table = table.set_column(index, pa.field("speed", pa.float32()),
                             pa.array([1.0, None, 1.0, 1.0, 1.0], type=pa.float32()))
    with pytest.raises(DataError, match=r"row 1, column 'speed': missing value"):
        validate_trajectories(table, "x.parquet", LANES)
