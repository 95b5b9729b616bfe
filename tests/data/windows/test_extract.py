"""laneintent.data.windows.extract: the labelled extraction of a recording and its split."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow as pa
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.features import FeatureBuffers
from tests.data.windows.helpers import (
    ALL_WINDOWS,
    GEOMETRY,
    random_scenes,
    scene,
    vehicle,
    windows_of,
)

# ---------------------------------------------------------------------------------------------
# Split


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=random_scenes(), seed=st.integers(0, 100))
def test_split_is_vehicle_disjoint_and_seeded(table: pa.Table, seed: int) -> None:
    config = replace(ALL_WINDOWS, lk_keep=0.5)
    out = windows_of(table, config, seed)
    assert out.equals(windows_of(table, config, seed))
    pairs = set(zip(out["vehicle_id"].to_pylist(), out["split"].to_pylist(), strict=True))
    vehicles = {v for v, _ in pairs}
    assert len(pairs) == len(vehicles)  # each vehicle in exactly one split
    assert set(out["split"].to_pylist()) <= {"train", "test"}


def test_split_is_stratified_by_lane_changing_vehicles() -> None:
    # Four lane changers and four keepers, test_fraction 0.25: every seed puts exactly one of
    # each in the test split (unstratified, 12 of 28 draws would not).
    f = np.arange(150)
    changers = [vehicle(v, f, np.where(f < 100, 3, 2), y0=50.0 * v) for v in range(1, 5)]
    keepers = [vehicle(v, f, 4, y0=50.0 * v) for v in range(5, 9)]
    table = scene(*changers, *keepers)
    counts = set()
    for seed in range(30):
        out = windows_of(table, seed=seed)
        test_vehicles = set(np.unique(out["vehicle_id"].to_numpy()[
            out["split"].to_numpy(zero_copy_only=False) == "test"]).tolist())
        counts.add((len(test_vehicles & {1, 2, 3, 4}), len(test_vehicles & {5, 6, 7, 8})))
    assert counts == {(1, 1)}


# ---------------------------------------------------------------------------------------------
# Chunks


def test_chunked_tables_equal_the_whole_table() -> None:
    # Chunks of 7 built by 2 threads with recycled feature buffers: each chunk (valid until
    # the next is requested) is the matching slice of the one-chunk table.
    f = np.arange(160)
    table = scene(vehicle(1, f, np.where(f < 100, 3, 2)),
                  *[vehicle(v, f, 4, y0=180.0 + 10 * v) for v in range(2, 6)])
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    whole = rec.table()
    at = 0
    for part in rec.tables(7, workers=2, pool=FeatureBuffers()):
        assert part.equals(whole.slice(at, part.num_rows))
        at += part.num_rows
    assert at == len(rec) == whole.num_rows > 7
