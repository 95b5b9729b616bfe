"""laneintent.data.windows.index: surrounding-vehicle selection, lateral state, tracks with gaps."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow as pa
import pytest

from laneintent.config import SmoothingConfig
from laneintent.data.schema import (
    SV_SLOTS,
)
from laneintent.data.windows.features import build_windows
from laneintent.data.windows.index import TrajectoryIndex
from tests.data.windows.helpers import (
    ALL_WINDOWS,
    FULL_SCENE,
    GEOMETRY,
    WIDTH,
    centre,
    feature,
    scene,
    slot,
    sv_scene,
    vehicle,
    windows_of,
)

# ---------------------------------------------------------------------------------------------
# Surrounding vehicles


def test_sv_ids_in_a_full_scene() -> None:
    index = TrajectoryIndex(sv_scene(FULL_SCENE), GEOMETRY)
    built = build_windows(index, [1], [59], ALL_WINDOWS)
    # Preceding/following nearest in lane; neighbours nearest along the road (-2 beats +4);
    # neighbour's preceding/following relative to the neighbour (11 is ahead of 10).
    np.testing.assert_array_equal(built.sv_ids[0], [2, 4, 6, 7, 8, 10, 11, 12])
    last = built.features[0, -1]
    expected_dx = [20.0, -15.0, 3.0, 25.0, -10.0, -2.0, 4.0, -30.0]
    expected_dy = [0.0, 0.0, -WIDTH, -WIDTH, -WIDTH, WIDTH, WIDTH, WIDTH]
    for s, (dx, dy) in enumerate(zip(expected_dx, expected_dy, strict=True)):
        name = SV_SLOTS[s]
        np.testing.assert_allclose(last[feature(f"{name}_dx")], dx, atol=1e-4)
        np.testing.assert_allclose(last[feature(f"{name}_dy")], dy, atol=1e-5)
        assert last[feature(f"{name}_dvx")] == 0 and last[feature(f"{name}_dvy")] == 0


def test_the_sv_set_is_chosen_at_the_last_history_frame() -> None:
    index = TrajectoryIndex(sv_scene(FULL_SCENE), GEOMETRY)
    # Asking for vehicle 6 (left lane, at +3 m): the TV (id 1) is its right neighbour.
    built = build_windows(index, [6], [59], ALL_WINDOWS)
    assert built.sv_ids[0, slot("right")] == 1
    assert built.sv_ids[0, slot("preceding")] == 7 and built.sv_ids[0, slot("following")] == 8


def test_vehicles_beyond_the_sv_range_are_replaced() -> None:
    table = sv_scene([(2, 3, 99.5), (3, 3, -100.5), (4, 2, 100.5), (5, 2, 150.0),
                       (6, 4, -99.0)])
    index = TrajectoryIndex(table, GEOMETRY)
    ids = build_windows(index, [1], [59], ALL_WINDOWS).sv_ids[0]
    assert ids[slot("preceding")] == 2          # 99.5 m: within range
    assert ids[slot("following")] == -1         # 100.5 m behind: out of range
    assert ids[slot("left")] == -1              # nearest left vehicle at 100.5 m
    assert ids[slot("right")] == 6
    narrow = replace(ALL_WINDOWS, sv_range_m=50.0)
    assert build_windows(index, [1], [59], narrow).sv_ids[0, slot("preceding")] == -1


@pytest.mark.parametrize("ahead_id, behind_id", [(6, 7), (7, 6)])
def test_equidistant_neighbours_tie_goes_to_the_one_ahead(ahead_id: int, behind_id: int) -> None:
    # Speed 10 m/s at 0.1 s steps moves local_y by exactly 1.0: the gaps stay exactly 5 m.
    others = [(ahead_id, 2, 5.0), (behind_id, 2, -5.0), (10, 4, -5.0), (11, 4, 5.0)]
    index = TrajectoryIndex(sv_scene(others), GEOMETRY)
    ids = build_windows(index, [1], [59], ALL_WINDOWS).sv_ids[0]
    assert ids[slot("left")] == ahead_id
    assert ids[slot("left_following")] == behind_id
    assert ids[slot("right")] == 11 and ids[slot("right_following")] == 10


# ---------------------------------------------------------------------------------------------
# Lateral state


def test_d_y_is_minus_one_and_plus_one_at_the_lane_borders() -> None:
    lane3 = GEOMETRY.lane(3)
    x = np.full(60, centre(3))
    x[59], x[57], x[55], x[53] = lane3.left, lane3.right, lane3.left + WIDTH / 4, lane3.left - 1
    index = TrajectoryIndex(scene(vehicle(1, range(60), 3, x=x)), GEOMETRY)
    d_y = build_windows(index, [1], [59], ALL_WINDOWS).features[0, :, feature("d_y")]
    assert d_y[19] == -1.0 and d_y[18] == 1.0 and d_y[17] == -0.5
    assert d_y[16] == -1.0  # outside its lane's borders: clipped, as in the paper
    assert d_y[15] == 0.0   # lane centre


def test_savgol_smoothing_changes_lateral_features_only() -> None:
    rng = np.random.default_rng(3)
    frames = np.arange(100)
    x = centre(3) + 0.01 * frames + rng.normal(0, 0.1, 100)
    table = scene(vehicle(1, frames, 3, x=x))
    raw = build_windows(TrajectoryIndex(table, GEOMETRY), [1], [80], ALL_WINDOWS).features[0]
    smooth_cfg = SmoothingConfig(method="savgol", window=11, order=2)
    smoothed = build_windows(TrajectoryIndex(table, GEOMETRY, smooth_cfg), [1], [80],
                             ALL_WINDOWS).features[0]
    np.testing.assert_array_equal(raw[:, feature("v_x")], smoothed[:, feature("v_x")])
    # The true lateral speed is 0.1 m/s; the smoothed estimate is far closer to it.
    raw_error = np.abs(raw[:, feature("v_y")] - 0.1).mean()
    smooth_error = np.abs(smoothed[:, feature("v_y")] - 0.1).mean()
    assert smooth_error < raw_error / 3


def test_savgol_smoothing_never_sees_frames_after_the_prediction_instant() -> None:
    rng = np.random.default_rng(4)
    frames = np.arange(100)
    x = centre(3) + rng.normal(0, 0.1, 100)
    future_changed = x.copy()
    future_changed[81:] += 1.5  # a jump right after the last history frame (80)
    smooth_cfg = SmoothingConfig(method="savgol", window=11, order=2)
    windows = [build_windows(TrajectoryIndex(scene(vehicle(1, frames, 3, x=xs)), GEOMETRY,
                                             smooth_cfg), [1], [80], ALL_WINDOWS).features[0]
               for xs in (x, future_changed)]
    np.testing.assert_array_equal(windows[0], windows[1])


def test_first_row_of_a_track_takes_the_forward_difference() -> None:
    frames = np.arange(100)
    # Vehicle 2 appears at frame 40 in lane 2 drifting right at 0.5 m/s from its first row on.
    drift = centre(2) + 0.05 * (np.arange(40, 100) - 40)
    table = scene(vehicle(1, frames, 3, y0=300.0),
                  vehicle(2, np.arange(40, 100), 2, x=drift, y0=303.0))
    index = TrajectoryIndex(table, GEOMETRY)
    first = int(np.flatnonzero((index.vehicle == 2) & (index.frame == 40))[0])
    np.testing.assert_allclose(index.v_y[first], 0.5, atol=1e-9)
    # The TV's window ending at 59 starts at 20: vehicle 2 is extrapolated back over the steps
    # before 40 with its first observed dvy, which is 0.5 m/s, not 0.
    window = build_windows(index, [1], [59], ALL_WINDOWS).features[0]
    dvy = window[:, feature("left_dvy")]
    np.testing.assert_allclose(np.abs(dvy), 0.5, atol=1e-5)
    dy = window[:, feature("left_dy")]
    np.testing.assert_allclose(np.diff(dy), dvy[1:] * 0.2, atol=1e-4)


# ---------------------------------------------------------------------------------------------
# Tracks


def test_tracks_with_missing_frames() -> None:
    frames = np.r_[np.arange(0, 50), np.arange(55, 150)]    # frames 50..54 missing
    gappy = vehicle(1, frames, 3)
    neighbour_frames = np.r_[np.arange(0, 120), np.arange(125, 150)]
    table = scene(gappy, vehicle(2, neighbour_frames, 2, y0=205.0))
    index = TrajectoryIndex(table, GEOMETRY)
    assert not index.gapless
    # No window's history may span the gap: the first complete history after it ends at 94.
    out = windows_of(table)
    tv1 = out.filter(pa.compute.equal(out["vehicle_id"], 1))["frame"].to_numpy()
    assert not np.isin(tv1, np.arange(50, 94)).any() and 94 in tv1
    # Vehicle 2 misses frames 120..124: as an SV of vehicle 1 at frame 130 those steps are
    # extrapolated, and equal the exact values here (constant relative speed).
    built = build_windows(index, [1], [130], ALL_WINDOWS)
    assert built.sv_ids[0, slot("left")] == 2
    np.testing.assert_allclose(built.features[0, :, feature("left_dx")], 5.0, atol=1e-4)
