"""Window builder: labels, TTLC, SV selection, features, files — on hand-built scenes."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from laneintent.config import PreprocessConfig, SmoothingConfig
from laneintent.errors import DataError
from laneintent.labels import LCL, LCR, LK
from laneintent.lanechanges import settled_lanes
from laneintent.schema import (
    FEATURE_NAMES,
    STATIC_NAMES,
    SV_SLOTS,
    validate_trajectories,
    window_schema,
)
from laneintent.sites import sim_geometry
from laneintent.windows import (
    TrajectoryIndex,
    WindowWriter,
    build_windows,
    buildable,
    extract_windows,
    read_windows,
)
from tests.conftest import make_trajectories

GEOMETRY = sim_geometry("us101")
WIDTH = 3.35
DT = 0.1
ALL_WINDOWS = PreprocessConfig(lk_keep=1.0, lk_stride_frames=1, workers=1)
"""Every LK window kept, so window sets are exactly predictable."""


def feature(name: str) -> int:
    return FEATURE_NAMES.index(name)


def slot(name: str) -> int:
    return SV_SLOTS.index(name)


def centre(lane: int) -> float:
    spec = GEOMETRY.lane(lane)
    return (spec.left + spec.right) / 2


def vehicle(vid: int, frames, lanes, *, x=None, y0: float = 200.0, speed=10.0,
            v_class: int = 2) -> dict[str, np.ndarray]:
    """Rows of one vehicle: ``lanes``/``x``/``speed`` per frame or constant; ``local_y`` from
    ``y0`` advancing ``speed`` m/s (so a constant speed keeps gaps between vehicles fixed)."""
    frames = np.asarray(frames, dtype=np.int64)
    lanes = np.broadcast_to(np.asarray(lanes), frames.shape).astype(np.int64)
    speed = np.broadcast_to(np.asarray(speed, dtype=float), frames.shape)
    if x is None:
        x = np.array([centre(int(lane)) for lane in lanes])
    x = np.broadcast_to(np.asarray(x, dtype=float), frames.shape)
    local_y = y0 + np.concatenate([[0.0], np.cumsum(speed[1:] * DT * np.diff(frames))])
    return {"vehicle_id": np.full(len(frames), vid), "frame": frames, "local_x": x,
            "local_y": local_y, "speed": speed, "lane_id": lanes,
            "v_class": np.full(len(frames), v_class)}


def scene(*vehicles: dict[str, np.ndarray], site: str = "us101",
          recording: str = "0750am-0805am") -> pa.Table:
    columns = {k: np.concatenate([v[k] for v in vehicles]) for k in vehicles[0]}
    order = np.lexsort((columns["frame"], columns["vehicle_id"]))
    columns = {k: v[order] for k, v in columns.items()}
    table = make_trajectories(columns, site=site, recording=recording)
    return validate_trajectories(table, "scene", GEOMETRY.lane_ids)


def windows_of(table: pa.Table, config: PreprocessConfig = ALL_WINDOWS, seed: int = 0):
    """The labelled window table of one recording (one chunk)."""
    return extract_windows(table, GEOMETRY, config, seed).table()


def features_of(table: pa.Table) -> np.ndarray:
    """``(N, T, 36)`` features of a binary-layout window table."""
    values = table.column("features").combine_chunks()
    return np.frombuffer(values.buffers()[1], "<f4").reshape(table.num_rows, 20, 36)


def frames_of(table: pa.Table, label: int) -> np.ndarray:
    mask = table.column("label_code").to_numpy() == label
    return table.column("frame").to_numpy()[mask]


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


# ---------------------------------------------------------------------------------------------
# Surrounding vehicles


def _sv_scene(others: list[tuple[int, int, float]], tv_lane: int = 3) -> pa.Table:
    """TV 1 in ``tv_lane`` at 300 m; others (id, lane, offset m) at the same speed, 60 frames."""
    frames = range(60)
    vehicles = [vehicle(1, frames, tv_lane, y0=300.0)]
    vehicles += [vehicle(vid, frames, lane, y0=300.0 + offset) for vid, lane, offset in others]
    return scene(*vehicles)


FULL_SCENE = [
    (2, 3, 20.0), (3, 3, 50.0), (4, 3, -15.0), (5, 3, -40.0),   # own lane
    (6, 2, 3.0), (7, 2, 25.0), (8, 2, -10.0), (9, 2, 60.0),      # left lane
    (10, 4, -2.0), (11, 4, 4.0), (12, 4, -30.0),                  # right lane
]


def test_sv_ids_in_a_full_scene() -> None:
    index = TrajectoryIndex(_sv_scene(FULL_SCENE), GEOMETRY)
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
    index = TrajectoryIndex(_sv_scene(FULL_SCENE), GEOMETRY)
    # Asking for vehicle 6 (left lane, at +3 m): the TV (id 1) is its right neighbour.
    built = build_windows(index, [6], [59], ALL_WINDOWS)
    assert built.sv_ids[0, slot("right")] == 1
    assert built.sv_ids[0, slot("preceding")] == 7 and built.sv_ids[0, slot("following")] == 8


def test_empty_slots_become_synthetic_vehicles_at_the_configured_offsets() -> None:
    # TV in lane 1 (no left lane); one vehicle in lane 2, none ahead or behind in lane 1.
    table = _sv_scene([(2, 2, 5.0)], tv_lane=1)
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
    index = TrajectoryIndex(_sv_scene([], tv_lane=3), GEOMETRY)
    config = replace(ALL_WINDOWS, synthetic_ahead_m=80.0, synthetic_behind_m=-20.0,
                     synthetic_beside_m=5.0, synthetic_lateral_lanes=2.0)
    last = build_windows(index, [1], [59], config).features[0, -1]
    assert last[feature("preceding_dx")] == 80.0
    assert last[feature("right_following_dx")] == -20.0
    assert last[feature("left_dx")] == 5.0
    assert last[feature("left_dy")] == np.float32(-2 * WIDTH)


def test_vehicles_beyond_the_sv_range_are_replaced() -> None:
    table = _sv_scene([(2, 3, 99.5), (3, 3, -100.5), (4, 2, 100.5), (5, 2, 150.0),
                       (6, 4, -99.0)])
    index = TrajectoryIndex(table, GEOMETRY)
    ids = build_windows(index, [1], [59], ALL_WINDOWS).sv_ids[0]
    assert ids[slot("preceding")] == 2          # 99.5 m: within range
    assert ids[slot("following")] == -1         # 100.5 m behind: out of range
    assert ids[slot("left")] == -1              # nearest left vehicle at 100.5 m
    assert ids[slot("right")] == 6
    narrow = replace(ALL_WINDOWS, sv_range_m=50.0)
    assert build_windows(index, [1], [59], narrow).sv_ids[0, slot("preceding")] == -1


def test_neighbour_lane_exists_only_where_the_auxiliary_lane_runs() -> None:
    # US-101 lane 5: its right neighbour (auxiliary lane 6) exists for 157.6 <= y <= 441.5.
    table = scene(vehicle(1, range(60), 5, y0=50.0), vehicle(2, range(60), 5, y0=300.0),
                  vehicle(3, range(60), 5, y0=400.0))
    index = TrajectoryIndex(table, GEOMETRY)
    built = build_windows(index, [1, 2, 3], [59, 59, 59], ALL_WINDOWS)
    right_yes = STATIC_NAMES.index("right_lane_yes")
    assert built.static[:, right_yes].tolist() == [0, 1, 0]  # at 109, 359 and 459 m


# ---------------------------------------------------------------------------------------------
# Target-vehicle features


def test_d_y_is_minus_one_and_plus_one_at_the_lane_borders() -> None:
    lane3 = GEOMETRY.lane(3)
    x = np.full(60, centre(3))
    x[59], x[57], x[55], x[53] = lane3.left, lane3.right, lane3.left + WIDTH / 4, lane3.left - 1
    index = TrajectoryIndex(scene(vehicle(1, range(60), 3, x=x)), GEOMETRY)
    d_y = build_windows(index, [1], [59], ALL_WINDOWS).features[0, :, feature("d_y")]
    assert d_y[19] == -1.0 and d_y[18] == 1.0 and d_y[17] == -0.5
    assert d_y[16] == -1.0  # outside its lane's borders: clipped, as in the paper
    assert d_y[15] == 0.0   # lane centre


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


# ---------------------------------------------------------------------------------------------
# Requests, gaps, files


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


# ---------------------------------------------------------------------------------------------
# Properties on random scenes


@st.composite
def random_scenes(draw) -> pa.Table:
    """1-4 vehicles on mainline lanes 1-5, random lane sequences (flicker included)."""
    vehicles = []
    for vid in range(1, draw(st.integers(1, 4)) + 1):
        start = draw(st.integers(0, 30))
        lanes = [draw(st.integers(1, 5))]
        length = draw(st.integers(45, 160))
        while len(lanes) < length:
            run = draw(st.integers(1, 60))
            step = draw(st.sampled_from([-1, 1]))
            lanes += [int(np.clip(lanes[-1] + step, 1, 5))] * run
        lanes = np.array(lanes[:length])
        vehicles.append(vehicle(vid, np.arange(start, start + length), lanes,
                                y0=200.0 + 8 * vid))
    return scene(*vehicles)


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
