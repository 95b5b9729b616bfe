"""Lateral and longitudinal tracking noise of a trajectory table, on hand-computed tracks."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.evaluation.fidelity.noise import (
    lane_keeping_frames,
    lateral_noise,
    longitudinal_noise,
)


def test_lane_keeping_frames_need_the_same_lane_four_seconds_either_side() -> None:
    # Vehicle 1: lane 2 for frames 0..59, lane 3 for 60..99. Vehicle 2: lane 4 throughout.
    vehicle = np.r_[np.ones(100, int), np.full(30, 2)]
    frame = np.r_[np.arange(100), np.arange(30)]
    lane = np.r_[np.full(60, 2), np.full(40, 3), np.full(30, 4)]
    keep = lane_keeping_frames(vehicle, frame, lane)
    # Frame 19 has lane 3 at frame 60, 41 frames on: kept; frame 20 (40 on) is not. After
    # the change, frame 100 (lane 2 at frame 59, 41 back) would be the first: none left.
    np.testing.assert_array_equal(np.flatnonzero(keep[:100]), np.arange(20))
    # Vehicle 2 never changes: every frame, up to its track's ends.
    assert keep[100:].all()
    # A gap in the frames counts by frame, not by row: lane 3 at frame 70 after a gap.
    keep = lane_keeping_frames(np.ones(4, int), np.array([0, 29, 30, 70]),
                               np.array([2, 2, 2, 3]))
    np.testing.assert_array_equal(keep, [True, True, False, False])


def test_lateral_noise_quantiles_and_autocorrelation_by_hand() -> None:
    # One lane keeper, local_x steps +0.01, -0.01, +0.02, -0.02 m per 0.1 s, repeated:
    # v_y = 0.1, -0.1, 0.2, -0.2, ... (the first row has none).
    steps = np.tile([0.01, -0.01, 0.02, -0.02], 10)
    local_x = np.r_[0.0, np.cumsum(steps)] + 5.0
    n = len(local_x)
    result = lateral_noise(np.ones(n, int), np.arange(n), local_x, np.full(n, 2),
                           lags_s=(0.1, 0.2, 0.4))
    assert result["n_frames"] == 40 and result["n_vehicles"] == 1
    # |v_y|: twenty 0.1 and twenty 0.2: the median interpolates halfway.
    assert result["abs_v_y"] == pytest.approx({"p50": 0.15, "p90": 0.2, "p99": 0.2})
    # Lag 0.4 s: the same value four frames on, r = 1. Lag 0.1 s: pairs (0.1, -0.1),
    # (-0.1, 0.2), (0.2, -0.2), (-0.2, 0.1), ... Lag 0.2 s: (0.1, 0.2), (-0.1, -0.2), ...
    v = np.tile([0.1, -0.1, 0.2, -0.2], 10)
    expected = [np.corrcoef(v[:-lag], v[lag:])[0, 1] for lag in (1, 2)]
    assert result["lag_s"] == [0.1, 0.2, 0.4]
    assert result["autocorrelation"][:2] == pytest.approx(expected, abs=1e-4)
    assert expected[1] == pytest.approx(0.8, abs=0.02)  # (0.1, 0.2) and (-0.1, -0.2) agree
    assert result["autocorrelation"][2] == pytest.approx(1.0)


def test_lateral_noise_leaves_out_frames_near_a_change_and_across_vehicles() -> None:
    # Vehicle 1 changes lane at frame 50 of 100: only its frames 1..9 and 90..99 keep the lane
    # 4 s either side; vehicle 2 (10 frames, constant v_y 1 m/s) all but its first row.
    vehicle = np.r_[np.ones(100, int), np.full(10, 2)]
    frame = np.r_[np.arange(100), np.arange(10)]
    local_x = np.r_[np.zeros(100), 0.1 * np.arange(10)]
    lane = np.r_[np.full(50, 2), np.full(50, 3), np.full(10, 4)]
    result = lateral_noise(vehicle, frame, local_x, lane)
    assert result["n_frames"] == 9 + 10 + 9 and result["n_vehicles"] == 2
    # 19 zeros and 9 ones: the 90th percentile interpolates between them at 0.3 * (28 - 1).
    values = np.r_[np.zeros(19), np.ones(9)]
    assert result["abs_v_y"]["p90"] == pytest.approx(np.quantile(values, 0.9), abs=1e-4)
    # Pairs pool over vehicles: (0, 0) pairs of vehicle 1 and (1, 1) pairs of vehicle 2 give
    # r = 1 up to 0.5 s. At 1.0 s neither has a pair of lane-keeping frames 10 frames apart
    # (rows 10 on from vehicle 1's last frames belong to vehicle 2, and do not pair).
    assert result["autocorrelation"] == [1.0, 1.0, 1.0, 1.0, None]


def test_longitudinal_noise_is_the_second_difference_on_lane_keepers() -> None:
    # local_y: steady 10 m/s plus a 0.01 m bump at frame 5: a_x = +1, -2, +1 m/s^2 there.
    local_y = np.arange(12) * 1.0
    local_y[5] += 0.01
    result = longitudinal_noise(np.ones(12, int), np.arange(12), local_y, np.full(12, 1))
    assert result["n_frames"] == 10  # the first two rows have no second difference
    a = np.zeros(10)
    a[2:5] = [1.0, 2.0, 1.0]
    assert result["abs_a_x"] == pytest.approx(
        {f"p{q}": np.quantile(a, q / 100) for q in (50, 90, 99)}, abs=1e-4)


def test_empty_and_short_tracks() -> None:
    from laneintent.evaluation.fidelity.noise import NOISE_QUANTILES

    empty = np.zeros(0)
    keep = lane_keeping_frames(empty, empty, empty)
    assert keep.shape == (0,) and keep.dtype == bool
    assert [f"p{round(100 * q)}" for q in NOISE_QUANTILES] == ["p50", "p90", "p99"]
    nothing = lateral_noise(empty, empty, empty, empty, lags_s=(0.1, 0.3))
    assert nothing == {"n_frames": 0, "n_vehicles": 0,
                       "abs_v_y": {"p50": None, "p90": None, "p99": None},
                       "lag_s": [0.1, 0.3], "autocorrelation": [None, None]}
    assert longitudinal_noise(empty, empty, empty, empty) == {
        "n_frames": 0, "abs_a_x": {"p50": None, "p90": None, "p99": None}}
    # Two rows: one v_y (0.5 m over 0.1 s); three rows: one a_x.
    two = lateral_noise(np.ones(2), np.arange(2), np.array([1.0, 1.05]), np.ones(2))
    assert two["n_frames"] == 1 and two["abs_v_y"]["p50"] == pytest.approx(0.5)
    three = longitudinal_noise(np.ones(3), np.arange(3), np.array([0.0, 1.0, 2.01]), np.ones(3))
    assert three == {"n_frames": 1, "abs_a_x": {"p50": 1.0, "p90": 1.0, "p99": 1.0}}


def test_quantiles_keep_four_places_and_the_keep_span_is_the_one_asked() -> None:
    # v_y 0.123456 m/s on a lane keeper: rounded to 0.1235.
    n = 30
    local_x = 0.0123456 * np.arange(n)
    result = lateral_noise(np.ones(n), np.arange(n), local_x, np.ones(n), lags_s=(0.1,))
    assert result["abs_v_y"] == {"p50": 0.1235, "p90": 0.1235, "p99": 0.1235}
    # Lane 2 for frames 0-14, lane 3 after: with 1 s either side only frames within 10 frames
    # of the change are left out; with the default 4 s every frame is.
    lane = np.where(np.arange(n) < 15, 2, 3)
    wiggle = local_x + 0.001 * (np.arange(n) % 2)
    assert lateral_noise(np.ones(n), np.arange(n), wiggle, lane)["n_frames"] == 0
    short = lateral_noise(np.ones(n), np.arange(n), wiggle, lane, keep_s=1.0, lags_s=(0.1,))
    assert short["n_frames"] == 4 + 5  # frames 1-4 and 25-29 (frame 0 has no v_y)
    assert longitudinal_noise(np.ones(n), np.arange(n), wiggle, lane)["n_frames"] == 0
    assert longitudinal_noise(np.ones(n), np.arange(n), wiggle, lane,
                              keep_s=1.0)["n_frames"] == 3 + 5  # a_x from frame 2 on


def test_a_frame_gap_is_no_acceleration() -> None:
    # Frames 0, 1, 2, then 5, 6, 7: a second difference needs two one-frame steps.
    frame = np.array([0, 1, 2, 5, 6, 7])
    local_y = np.array([0.0, 1.0, 2.0, 5.0, 6.0, 7.5])
    result = longitudinal_noise(np.ones(6), frame, local_y, np.ones(6))
    assert result["n_frames"] == 2  # frame 2 (a_x 0) and frame 7 (a_x 50 m/s^2)
    assert result["abs_a_x"]["p50"] == pytest.approx(25.0)


def test_the_table_versions_read_their_columns_and_pass_the_options() -> None:
    import pyarrow as pa

    from laneintent.evaluation.fidelity.noise import table_lateral_noise, table_longitudinal_noise

    n = 30
    lane = np.where(np.arange(n) < 15, 2, 3)
    rng = np.random.default_rng(0)
    table = pa.table({"vehicle_id": np.ones(n, dtype=np.int64), "frame": np.arange(n),
                      "local_x": rng.normal(0, 0.01, n),
                      "local_y": np.cumsum(rng.uniform(0.9, 1.1, n)),
                      "lane_id": lane, "other": np.zeros(n)})
    columns = [table.column(c).to_numpy() for c in ("vehicle_id", "frame")]
    assert table_lateral_noise(table, keep_s=1.0, lags_s=(0.2,)) == lateral_noise(
        *columns, table.column("local_x").to_numpy(), lane, keep_s=1.0, lags_s=(0.2,))
    got = table_longitudinal_noise(table, keep_s=1.0)
    assert got == longitudinal_noise(*columns, table.column("local_y").to_numpy(), lane,
                                     keep_s=1.0)
    assert got["n_frames"] == 8
