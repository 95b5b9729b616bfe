"""laneintent.data.windows.labels: LCL/LK/LCR labels, TTLC and skip reasons — on hand-built
scenes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow as pa
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.lanechanges import settled_lanes
from laneintent.data.schema import window_schema
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.labels import SKIP_REASONS
from tests.data.windows.helpers import (
    ALL_WINDOWS,
    GEOMETRY,
    frames_of,
    random_scenes,
    scene,
    vehicle,
    windows_of,
)

# ---------------------------------------------------------------------------------------------
# Labels and TTLC


def test_left_change_yields_lcl_windows_with_exact_ttlc() -> None:
    # Lane 3 until frame 99, lane 2 from frame 100 (the change frame F) to 199.
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)))
    out = windows_of(table)
    lcl = out.filter(pa.compute.equal(out["label_code"], LCL))
    np.testing.assert_array_equal(lcl["frame"].to_numpy(), np.arange(60, 100))
    np.testing.assert_array_equal(lcl["ttlc"].to_numpy(),
                                  (np.arange(40, 0, -1) / 10).astype(np.float32))
    assert set(lcl["label"].to_pylist()) == {"LCL"}
    assert not (out["label_code"].to_numpy() == LCR).any()
    # LK: full history (t >= 39) and a same-lane horizon on either side of the change.
    np.testing.assert_array_equal(frames_of(out, LK),
                                  np.r_[np.arange(39, 60), np.arange(100, 160)])
    lk = out.filter(pa.compute.equal(out["label_code"], LK))
    assert set(lk["ttlc"].to_pylist()) == {6.0}


def test_right_change_yields_lcr_windows() -> None:
    table = scene(vehicle(1, range(150), np.where(np.arange(150) < 90, 2, 3)))
    out = windows_of(table)
    np.testing.assert_array_equal(frames_of(out, LCR), np.arange(50, 90))
    lcr = out.filter(pa.compute.equal(out["label_code"], LCR))
    assert lcr["ttlc"].to_numpy()[-1] == np.float32(0.1)
    assert set(lcr["label"].to_pylist()) == {"LCR"}
    assert not (out["label_code"].to_numpy() == LCL).any()


def test_lane_keeper_yields_lk_windows_with_ttlc_6() -> None:
    table = scene(vehicle(7, range(150), 4))
    out = windows_of(table)
    np.testing.assert_array_equal(out["frame"].to_numpy(), np.arange(39, 110))
    assert set(out["label"].to_pylist()) == {"LK"}
    assert set(out["ttlc"].to_pylist()) == {6.0}


def test_lk_stride_and_keep_fraction() -> None:
    table = scene(vehicle(7, range(150), 4))
    strided = windows_of(table, replace(ALL_WINDOWS, lk_stride_frames=10))
    np.testing.assert_array_equal(strided["frame"].to_numpy(), np.arange(39, 110, 10))
    half = replace(ALL_WINDOWS, lk_stride_frames=10, lk_keep=0.5)
    kept = {seed: tuple(windows_of(table, half, seed)["frame"].to_pylist()) for seed in range(8)}
    assert all(len(frames) == 4 and set(frames) <= set(range(39, 110, 10))
               for frames in kept.values())
    assert kept[0] == tuple(windows_of(table, half, 0)["frame"].to_pylist())
    assert len(set(kept.values())) > 1  # the seed decides which half


def test_lane_id_flicker_is_not_a_lane_change() -> None:
    lanes = np.full(150, 3)
    lanes[80:83] = 2  # 0.3 s < min_dwell_s = 0.5 s
    out = windows_of(scene(vehicle(1, range(150), lanes)))
    assert set(out["label"].to_pylist()) == {"LK"}
    np.testing.assert_array_equal(out["frame"].to_numpy(), np.arange(39, 110))


def test_every_change_of_a_vehicle_is_one_event() -> None:
    # 3 -> 2 at frame 100, 2 -> 1 at frame 120 (within one horizon).
    lanes = np.select([np.arange(220) < 100, np.arange(220) < 120], [3, 2], 1)
    rec = extract_windows(scene(vehicle(1, range(220), lanes)), GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    assert rec.report["events_left"] == 2 and rec.report["events_used"] == 2
    lcl = out.filter(pa.compute.equal(out["label_code"], LCL))
    frames, ttlc = lcl["frame"].to_numpy(), lcl["ttlc"].to_numpy()
    np.testing.assert_array_equal(frames, np.arange(60, 120))
    # Up to frame 99 the next change is the one at 100; from 100 on the one at 120.
    expected = np.where(frames < 100, 100 - frames, 120 - frames) / 10
    np.testing.assert_array_equal(ttlc, expected.astype(np.float32))


def test_return_within_horizon_is_neither_lc_nor_lk() -> None:
    # 3 -> 2 at frame 100, back to 3 at frame 110: lane at t and t + 4 s agree for most t.
    lanes = np.where((np.arange(200) >= 100) & (np.arange(200) < 110), 2, 3)
    rec = extract_windows(scene(vehicle(1, range(200), lanes)), GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    # t in 60..69 sees lane 2 at t + 40 (100..109): LCL; t in 70..99 sees lane 3 again.
    np.testing.assert_array_equal(frames_of(out, LCL), np.arange(60, 70))
    np.testing.assert_array_equal(frames_of(out, LCR), np.arange(100, 110))
    lk = frames_of(out, LK)
    assert not np.isin(lk, np.arange(60, 110)).any()
    assert rec.report["lc_windows_dropped"]["returned_within_horizon"] == 30


def test_ramp_lanes_produce_no_labels() -> None:
    # US-101: on-ramp 7 (0..157.6 m) merges into auxiliary lane 6, which then changes to 5.
    frames = np.arange(200)
    lanes = np.select([frames < 60, frames < 150], [7, 6], 5)
    table = scene(vehicle(1, frames, lanes, y0=50.0, speed=15.0))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    assert rec.report["events_left"] == 1  # only 6 -> 5; 7 -> 6 is a ramp merge
    np.testing.assert_array_equal(frames_of(out, LCL), np.arange(110, 150))
    # Windows ending on the ramp (t < 60) are no windows at all.
    assert out["frame"].to_numpy().min() >= 60
    # LK windows must not have the merge inside their horizon.
    assert not np.isin(frames_of(out, LK), np.arange(20, 60)).any()


def test_short_history_event_is_skipped_and_counted() -> None:
    # The vehicle appears at frame 0 and changes lane at frame 30: no window has 40 frames.
    table = scene(vehicle(1, range(100), np.where(np.arange(100) < 30, 3, 2)),
                  vehicle(2, range(100), 1))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    assert rec.report["events_skipped"]["short_history"] == 1
    assert rec.report["events_used"] == 0
    assert rec.report["lc_windows_dropped"]["short_history"] == 40
    assert rec.report["windows"]["LCL"] == 0


def test_reversed_within_horizon_is_dropped_and_counted() -> None:
    # 3 -> 2 at frame 100 (left), 2 -> 3 at 110, 3 -> 4 at 120: the left change's candidates
    # t = 80..99 see lane 4 at t + 40 (the opposite side), t = 70..79 see lane 3 again.
    f = np.arange(200)
    lanes = np.select([f < 100, f < 110, f < 120], [3, 2, 3], 4)
    rec = extract_windows(scene(vehicle(1, f, lanes)), GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    np.testing.assert_array_equal(frames_of(out, LCL), np.arange(60, 70))
    # 2 -> 3 (candidates from its previous change at 100) and 3 -> 4 (from 110): both rightward
    # at the horizon.
    np.testing.assert_array_equal(frames_of(out, LCR), np.arange(100, 120))
    dropped = rec.report["lc_windows_dropped"]
    assert dropped["reversed_within_horizon"] == 20
    assert dropped["returned_within_horizon"] == 10
    assert not np.isin(frames_of(out, LK), np.arange(60, 120)).any()


def test_lc_stride_steps_back_from_the_change_to_the_horizon() -> None:
    # lc_stride_frames = 3: t = 99, 96, ..., 60 (TTLC 0.1, 0.4, ..., 4.0 s; 40 = 1 + 13 x 3).
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)))
    out = windows_of(table, replace(ALL_WINDOWS, lc_stride_frames=3))
    lcl = out.filter(pa.compute.equal(out["label_code"], LCL))
    np.testing.assert_array_equal(lcl["frame"].to_numpy(), np.arange(60, 100, 3))
    np.testing.assert_array_equal(lcl["ttlc"].to_numpy(),
                                  np.arange(40, 0, -3).astype(np.float32) / 10)
    # The LC stride leaves the LK windows alone.
    np.testing.assert_array_equal(frames_of(out, LK),
                                  np.r_[np.arange(39, 60), np.arange(100, 160)])


def test_lk_grid_starts_at_the_first_full_history_frame() -> None:
    # Track from frame 13: first full 40-frame history at 52, then every 10 frames while the
    # horizon (t + 40 <= 162) is observed.
    table = scene(vehicle(1, range(13, 163), 4))
    out = windows_of(table, replace(ALL_WINDOWS, lk_stride_frames=10))
    np.testing.assert_array_equal(out["frame"].to_numpy(), np.arange(52, 123, 10))


def test_lk_needs_a_fully_observed_horizon() -> None:
    # Frames 0..89 and 95..100 (a gap of 5): only t = 39..49 see every frame up to t + 40.
    table = scene(vehicle(1, np.r_[0:90, 95:101], 4))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    np.testing.assert_array_equal(rec.table()["frame"].to_numpy(), np.arange(39, 50))
    assert rec.report["lk_candidates"] == 11


def test_no_lk_windows_on_a_ramp_lane() -> None:
    # Vehicle 1 stays on on-ramp lane 7 for 15 s; vehicle 2 keeps mainline lane 5.
    f = np.arange(150)
    table = scene(vehicle(1, f, 7, y0=5.0, speed=1.0), vehicle(2, f, 5))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    assert set(out["vehicle_id"].to_pylist()) == {2}
    np.testing.assert_array_equal(frames_of(out, LK), np.arange(39, 110))
    assert rec.report["lk_candidates"] == 71


def test_short_history_is_the_reason_even_when_the_lane_also_reverses() -> None:
    # 3 -> 2 at 30 (left), 2 -> 3 at 40, 3 -> 4 at 50 on a track from frame 0. All 40
    # candidates of the left change lack history (t < 39), although t = 10..29 would also see
    # lane 4 (the other side) at t + 40; the right change at 40 keeps t = 39 only (30..38 are
    # short), the one at 50 keeps t = 40..49.
    f = np.arange(100)
    lanes = np.select([f < 30, f < 40, f < 50], [3, 2, 3], 4)
    rec = extract_windows(scene(vehicle(1, f, lanes)), GEOMETRY, ALL_WINDOWS, 0)
    out = rec.table()
    np.testing.assert_array_equal(frames_of(out, LCR), np.arange(39, 50))
    lcr = out.filter(pa.compute.equal(out["label_code"], LCR))
    np.testing.assert_array_equal(lcr["ttlc"].to_numpy(),
                                  np.r_[1, np.arange(10, 0, -1)].astype(np.float32) / 10)
    np.testing.assert_array_equal(frames_of(out, LK), np.arange(50, 60))
    assert rec.report["lc_windows_dropped"] == {"short_history": 49, "interim_lane": 0,
                                                "returned_within_horizon": 0,
                                                "reversed_within_horizon": 0}
    assert rec.report["events_skipped"] == {"short_history": 1, "interim_lane": 0,
                                            "returned_within_horizon": 0,
                                            "reversed_within_horizon": 0}
    assert rec.report["events_used"] == 2


def test_labelled_rows_have_the_window_table_types() -> None:
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    schema = window_schema(ALL_WINDOWS.steps, ALL_WINDOWS.feature_layout)
    labelled = rec.labelled
    assert labelled.label_code.dtype == schema.field("label_code").type.to_pandas_dtype()
    assert labelled.ttlc.dtype == schema.field("ttlc").type.to_pandas_dtype()
    assert labelled.label_code.dtype == np.int8 and labelled.ttlc.dtype == np.float32
    np.testing.assert_array_equal(np.unique(labelled.label_code), [LCL, LK])
    assert labelled.ttlc.max() == np.float32(6.0) and labelled.ttlc.min() == np.float32(0.1)


# ---------------------------------------------------------------------------------------------
# Properties on random scenes


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(table=random_scenes(), seed=st.integers(0, 3))
def test_labels_equal_the_lane_relation(table: pa.Table, seed: int) -> None:
    config = replace(ALL_WINDOWS, lk_keep=0.5, lk_stride_frames=3)
    out = windows_of(table, config, seed)
    vehicle_ids = table["vehicle_id"].to_numpy()
    frame = table["frame"].to_numpy()
    settled = settled_lanes(vehicle_ids, table["lane_id"].to_numpy(), config.min_dwell_frames)
    lane_at = {(int(v), int(f)): int(lane) for v, f, lane in zip(vehicle_ids, frame, settled,
                                                                strict=True)}
    last_frame = {int(v): int(frame[vehicle_ids == v].max()) for v in np.unique(vehicle_ids)}
    for vid, t, code, ttlc in zip(out["vehicle_id"].to_numpy(), out["frame"].to_numpy(),
                                  out["label_code"].to_numpy(), out["ttlc"].to_numpy(),
                                  strict=True):
        vid, t = int(vid), int(t)
        horizon_end = min(t + 40, last_frame[vid])
        now, later = lane_at[(vid, t)], lane_at[(vid, horizon_end)]
        expected = LK if later == now else (LCL if later < now else LCR)
        assert code == expected
        future = [lane_at[(vid, f)] for f in range(t, horizon_end + 1)]
        if code == LK:
            assert ttlc == 6.0 and t + 40 <= last_frame[vid] and set(future) == {now}
        else:
            assert 0 < ttlc <= 4.0
            first_change = next(i for i, lane in enumerate(future) if lane != now)
            assert ttlc == np.float32(first_change / 10)
        assert all(lane_at.get((vid, f)) is not None for f in range(t - 39, t + 1))


def test_the_report_counts_events_candidates_and_windows() -> None:
    # One left change at frame 100 of a 200-frame track, every LK window kept.
    table = scene(vehicle(1, range(200), np.where(np.arange(200) < 100, 3, 2)))
    report = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0).labelled.report
    assert report == {
        "events_left": 1,
        "events_right": 0,
        "events_used": 1,
        "events_skipped": dict.fromkeys(SKIP_REASONS, 0),
        "lc_windows_dropped": dict.fromkeys(SKIP_REASONS, 0),
        "lk_candidates": 81,
        "windows": {"LCL": 40, "LK": 81, "LCR": 0},
    }
    assert list(report) == ["events_left", "events_right", "events_used", "events_skipped",
                            "lc_windows_dropped", "lk_candidates", "windows"]


def test_skipped_events_are_counted_by_the_candidate_nearest_the_change() -> None:
    # Vehicle 1: a clean left change at 100 (40 LCL). Vehicle 2 (frames 20..199): left at 70,
    # back right at 80. Its left change's candidates t = 59..69 are back in lane 3 at t + 40
    # (returned), t = 30..58 lack history: the event is skipped for "returned", the reason of
    # its candidate nearest the change. The right change keeps t = 70..79.
    f = np.arange(200)
    f2 = np.arange(20, 200)
    table = scene(vehicle(1, f, np.where(f < 100, 3, 2)),
                  vehicle(2, f2, np.select([f2 < 70, f2 < 80], [3, 2], 3), y0=260.0))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    assert rec.labelled.report == {
        "events_left": 2,
        "events_right": 1,
        "events_used": 2,
        "events_skipped": {"short_history": 0, "interim_lane": 0,
                           "returned_within_horizon": 1, "reversed_within_horizon": 0},
        "lc_windows_dropped": {"short_history": 29, "interim_lane": 0,
                               "returned_within_horizon": 11, "reversed_within_horizon": 0},
        # Vehicle 1: t = 39..59 and 100..159; vehicle 2: t = 80..159.
        "lk_candidates": 81 + 80,
        "windows": {"LCL": 40, "LK": 161, "LCR": 10},
    }
    out = rec.table()
    v2 = out.filter(pa.compute.equal(out["vehicle_id"], 2))
    np.testing.assert_array_equal(frames_of(v2, LCR), np.arange(70, 80))
    np.testing.assert_array_equal(frames_of(v2, LK), np.arange(80, 160))
    assert not (v2["label_code"].to_numpy() == LCL).any()
