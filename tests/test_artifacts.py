import json

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from laneintent.artifacts import atomic_path, write_json, write_parquet


def test_failure_inside_atomic_path_keeps_previous_file(tmp_path) -> None:
    target = tmp_path / "out.json"
    write_json({"a": 1}, target)
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("boom")
    assert json.loads(target.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_write_parquet_round_trip(tmp_path) -> None:
    table = pa.table({"x": [1, 2, 3]})
    write_parquet(table, tmp_path / "sub" / "t.parquet")
    assert pq.read_table(tmp_path / "sub" / "t.parquet").equals(table)
