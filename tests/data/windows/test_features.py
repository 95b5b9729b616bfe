"""laneintent.data.windows.features: feature rows, synthetic vehicles, static features, requests."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from laneintent.data.schema import (
    STATIC_NAMES,
    SV_SLOTS,
)
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.features import build_windows, buildable
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.errors import DataError
from tests.data.windows.helpers import (
    ALL_WINDOWS,
    DT,
    GEOMETRY,
    WIDTH,
    centre,
    feature,
    features_of,
    scene,
    slot,
    sv_scene,
    vehicle,
)

# ---------------------------------------------------------------------------------------------
# Synthetic vehicles and static features


def test_empty_slots_become_synthetic_vehicles_at_the_configured_offsets() -> None:
    # TV in lane 1 (no left lane); one vehicle in lane 2, none ahead or behind in lane 1.
    table = sv_scene([(2, 2, 5.0)], tv_lane=1)
    index = TrajectoryIndex(table, GEOMETRY)
    built = build_windows(index, [1], [59], ALL_WINDOWS)
    ids = built.sv_ids[0]
    assert ids[slot("right")] == 2
    assert (np.delete(ids, slot("right")) == -1).all()
    window = built.features[0]
    expected = {
        "preceding": (100.0, 0.0), "following": (-35.0, 0.0),
        "left": (0.0, -WIDTH), "left_preceding": (100.0, -WIDTH),
        "left_following": (-35.0, -WIDTH),
        "right_preceding": (100.0, WIDTH), "right_following": (-35.0, WIDTH),
    }
    for name, (dx, dy) in expected.items():  # constant over all 20 steps
        np.testing.assert_array_equal(window[:, feature(f"{name}_dx")], np.float32(dx))
        np.testing.assert_array_equal(window[:, feature(f"{name}_dy")], np.float32(dy))
        np.testing.assert_array_equal(window[:, feature(f"{name}_dvx")], 0.0)
        np.testing.assert_array_equal(window[:, feature(f"{name}_dvy")], 0.0)
    static = dict(zip(STATIC_NAMES, built.static[0], strict=True))
    assert static == {"class_m": 0, "class_a": 1, "class_t": 0, "left_lane_no": 1,
                      "left_lane_yes": 0, "right_lane_no": 0, "right_lane_yes": 1}


def test_synthetic_offsets_are_parameters() -> None:
    index = TrajectoryIndex(sv_scene([], tv_lane=3), GEOMETRY)
    config = replace(ALL_WINDOWS, synthetic_ahead_m=80.0, synthetic_behind_m=-20.0,
                     synthetic_beside_m=5.0, synthetic_lateral_lanes=2.0)
    last = build_windows(index, [1], [59], config).features[0, -1]
    assert last[feature("preceding_dx")] == 80.0
    assert last[feature("right_following_dx")] == -20.0
    assert last[feature("left_dx")] == 5.0
    assert last[feature("left_dy")] == np.float32(-2 * WIDTH)


def test_neighbour_lane_exists_only_where_the_auxiliary_lane_runs() -> None:
    # US-101 lane 5: its right neighbour (auxiliary lane 6) exists for 157.6 <= y <= 441.5.
    table = scene(vehicle(1, range(60), 5, y0=50.0), vehicle(2, range(60), 5, y0=300.0),
                  vehicle(3, range(60), 5, y0=400.0))
    index = TrajectoryIndex(table, GEOMETRY)
    built = build_windows(index, [1, 2, 3], [59, 59, 59], ALL_WINDOWS)
    right_yes = STATIC_NAMES.index("right_lane_yes")
    assert built.static[:, right_yes].tolist() == [0, 1, 0]  # at 109, 359 and 459 m


# ---------------------------------------------------------------------------------------------
# Target-vehicle and surrounding-vehicle features


def test_downsampling_keeps_the_last_frame() -> None:
    frames = np.arange(100)
    table = scene(vehicle(1, frames, 3, speed=frames / 100.0))  # speed encodes the frame
    index = TrajectoryIndex(table, GEOMETRY)
    v_x = build_windows(index, [1], [77], ALL_WINDOWS).features[0, :, feature("v_x")]
    np.testing.assert_array_equal(v_x, (np.arange(39, 78, 2) / 100.0).astype(np.float32))
    assert v_x[-1] == np.float32(0.77)
    other = replace(ALL_WINDOWS, history_frames=10, downsample=3)  # frames 68, 71, 74, 77
    v_x = build_windows(index, [1], [77], other).features[0, :, feature("v_x")]
    np.testing.assert_array_equal(v_x, (np.array([68, 71, 74, 77]) / 100.0).astype(np.float32))


def test_hand_computed_window() -> None:
    """One window, every feature computed here independently, to 1e-6."""
    t = 80
    frames = np.arange(100)
    tv_x = centre(3) + 0.002 * (frames - 40.0) ** 2 / 10   # drifting right, accelerating
    tv_speed = 12.0 + 0.01 * frames
    lead_x = centre(3) + 0.1 * np.sin(frames / 7.0)
    late_frames = np.arange(t - 10, 100)                   # enters the scene 1 s before t
    tv = vehicle(1, frames, 3, x=tv_x, speed=tv_speed, y0=300.0)
    lead = vehicle(2, frames, 3, x=lead_x, speed=14.0, y0=330.0)
    late = vehicle(3, late_frames, 2, speed=11.0, y0=300.0 + 40.0, v_class=3)
    index = TrajectoryIndex(scene(tv, lead, late), GEOMETRY)
    got = build_windows(index, [1], [t], ALL_WINDOWS).features[0].astype(np.float64)

    def velocity(x: np.ndarray) -> np.ndarray:
        v = np.diff(x) / DT
        return np.concatenate([[v[0]], v])

    samples = np.arange(t - 38, t + 1, 2)
    k_of = {int(f): i for i, f in enumerate(frames)}
    expected = np.empty((20, 36))
    tv_vy = velocity(tv_x)
    left, width = GEOMETRY.lane(3).left, GEOMETRY.lane(3).right - GEOMETRY.lane(3).left
    tv_y = tv["local_y"]
    for k, f in enumerate(samples):
        i = k_of[int(f)]
        expected[k, 0] = tv_x[i] - tv_x[k_of[int(samples[0])]]
        expected[k, 1] = np.clip(2 * (tv_x[i] - left) / width - 1, -1, 1)
        expected[k, 2] = tv_vy[i]
        expected[k, 3] = tv_speed[i]
    # Preceding: vehicle 2 (+30 m at frame 0, faster), present throughout.
    lead_vy = velocity(lead_x)
    for k, f in enumerate(samples):
        i = k_of[int(f)]
        base = 4 + 4 * slot("preceding")
        expected[k, base:base + 4] = [lead["local_y"][i] - tv_y[i], lead_x[i] - tv_x[i],
                                      14.0 - tv_speed[i], lead_vy[i] - tv_vy[i]]
    # Left neighbour: vehicle 3, observed from frame t - 10 = sample 14 on; before that its
    # relative position is extrapolated back from sample 14 with constant relative velocity.
    late_x = centre(2)
    base = 4 + 4 * slot("left")
    first_seen = 14
    for k, f in enumerate(samples):
        i = k_of[int(f)]
        if k >= first_seen:
            j = int(f) - (t - 10)
            expected[k, base:base + 4] = [late["local_y"][j] - tv_y[i], late_x - tv_x[i],
                                          11.0 - tv_speed[i], 0.0 - tv_vy[i]]
    n = k_of[int(samples[first_seen])]
    j = int(samples[first_seen]) - (t - 10)
    dx_n, dy_n = late["local_y"][j] - tv_y[n], late_x - tv_x[n]
    dvx_n, dvy_n = 11.0 - tv_speed[n], 0.0 - tv_vy[n]
    for k in range(first_seen):
        gap = (first_seen - k) * 2 * DT
        expected[k, base:base + 4] = [dx_n - dvx_n * gap, dy_n - dvy_n * gap, dvx_n, dvy_n]
    # Everything else is synthetic: the left lane's preceding/following, the right lane, and
    # the own lane's follower.
    synthetic = {"following": (-35.0, 0.0), "left_preceding": (100.0, -WIDTH),
                 "left_following": (-35.0, -WIDTH), "right": (0.0, WIDTH),
                 "right_preceding": (100.0, WIDTH), "right_following": (-35.0, WIDTH)}
    for name, (dx, dy) in synthetic.items():
        base = 4 + 4 * slot(name)
        expected[:, base:base + 4] = [dx, dy, 0.0, 0.0]
    np.testing.assert_allclose(got, expected, rtol=1e-6, atol=1e-6)


# ---------------------------------------------------------------------------------------------
# Requests


def test_build_windows_matches_the_labelled_table() -> None:
    table = scene(*[vehicle(vid, range(120), lane, y0=200.0 + 7 * vid)
                    for vid, lane in [(1, 2), (2, 3), (3, 3), (4, 1)]],
                  vehicle(5, range(120), np.where(np.arange(120) < 90, 4, 3), y0=210.0))
    rec = extract_windows(table, GEOMETRY, ALL_WINDOWS, 0)
    labelled = rec.table()
    index = TrajectoryIndex(table, GEOMETRY)
    built = build_windows(index, labelled["vehicle_id"].to_numpy(),
                          labelled["frame"].to_numpy(), ALL_WINDOWS)
    np.testing.assert_array_equal(features_of(labelled), built.features)
    for s, name in enumerate(SV_SLOTS):
        np.testing.assert_array_equal(labelled[f"sv_{name}"].to_numpy(), built.sv_ids[:, s])


def test_a_request_without_full_history_is_refused() -> None:
    index = TrajectoryIndex(scene(vehicle(1, range(10, 60), 3)), GEOMETRY)
    assert buildable(index, [1, 1, 1, 2], [48, 47, 70, 50], ALL_WINDOWS).tolist() == [
        True, False, False, False]
    with pytest.raises(DataError, match="vehicle 1 has no row at frame 47"):
        build_windows(index, [1], [47], ALL_WINDOWS)
