"""Fidelity measures read the right features; the comparison's numbers by hand."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FEATURE_NAMES
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.fidelity import compare, fidelity_report, window_measures


def _windows() -> WindowSet:
    labels = np.array([LK, LK, LCL, LCL, LCR])
    ttlc = np.array([6.0, 6.0, 0.5, 2.5, 1.0])
    seq = np.zeros((5, 20, 36), np.float32)
    f = FEATURE_NAMES.index
    seq[:, -1, f("y")] = [0.1, -0.3, -1.2, -0.2, 0.9]
    seq[:, -1, f("d_y")] = [0.5, -0.25, -0.9, 0.1, 0.8]
    seq[:, -1, f("v_y")] = [-0.05, 0.2, -0.8, -0.1, 0.6]
    seq[:, -1, f("v_x")] = [10.0, 12.0, 14.0, 16.0, 18.0]
    seq[:, -1, f("preceding_dx")] = [25.0, 100.0, 40.0, 100.0, 12.0]
    seq[:, 0, f("v_y")] = 9.0  # an older step: never read
    return WindowSet(seq, np.zeros((5, 7), np.float32), labels, ttlc, np.array(list("abcde")),
                     np.full(5, "us101"))


def test_window_measures_read_the_last_step_per_class_and_ttlc_bin() -> None:
    m = window_measures(_windows(), synthetic_ahead_m=100.0)
    np.testing.assert_allclose(m["lk_abs_v_y"], [0.05, 0.2], rtol=1e-6)
    np.testing.assert_allclose(m["lk_abs_lateral_displacement"], [0.1, 0.3], rtol=1e-6)
    np.testing.assert_allclose(m["lk_abs_lane_offset"], [0.5, 0.25], rtol=1e-6)
    np.testing.assert_allclose(m["lc_left_abs_v_y_ttlc_0_1"], [0.8], rtol=1e-6)
    np.testing.assert_allclose(m["lc_left_abs_v_y_ttlc_2_3"], [0.1], rtol=1e-6)
    assert len(m["lc_left_abs_v_y_ttlc_1_2"]) == 0
    # TTLC 1.0 lies in (0, 1], not (1, 2].
    np.testing.assert_allclose(m["lc_right_abs_lateral_displacement_ttlc_0_1"], [0.9],
                               rtol=1e-6)
    np.testing.assert_allclose(m["speed"], [10, 12, 14, 16, 18])
    np.testing.assert_allclose(m["space_headway"], [25.0, 40.0, 12.0])  # synthetic 100 m out


def test_neighbour_measures_pool_the_real_neighbours_of_lane_keepers_by_lane() -> None:
    from laneintent.evaluation.fidelity import neighbour_measures

    windows = _windows()
    seq, f = windows.sequences, FEATURE_NAMES.index
    # Window 0 (LK): a preceding vehicle drifting left, a right neighbour moving only
    # longitudinally until the last step; every other slot synthetic (all zeros).
    seq[0, :, f("preceding_dvx")] = 1.0
    seq[0, -1, f("preceding_dvy")] = -0.4
    seq[0, :, f("right_following_dvx")] = -2.0
    seq[0, -1, f("right_following_dvy")] = 0.3
    # Window 1 (LK): a left neighbour whose dvy is 0 at the last step but not before (real).
    seq[1, 5, f("left_dvy")] = 0.2
    # Window 2 (LCL): never read.
    seq[2, :, f("left_preceding_dvy")] = 5.0
    m = neighbour_measures(windows)
    assert set(m) == {"own_lane_abs_dvy_lk", "left_lane_abs_dvy_lk", "right_lane_abs_dvy_lk"}
    np.testing.assert_allclose(m["own_lane_abs_dvy_lk"], [0.4], rtol=1e-6)
    np.testing.assert_allclose(m["left_lane_abs_dvy_lk"], [0.0])
    np.testing.assert_allclose(m["right_lane_abs_dvy_lk"], [0.3], rtol=1e-6)
    # Through the report: compared like the window measures, under its own key.
    report = fidelity_report(window_measures(windows, 100.0), window_measures(windows, 100.0),
                             {}, neighbours=(m, m))
    assert report["neighbour_lateral"]["own_lane_abs_dvy_lk"]["ks"] == 0.0
    assert "neighbour_lateral" not in fidelity_report({}, {}, {})


def test_compare_quantiles_ratios_and_distances() -> None:
    sim = {"a": np.arange(0.0, 11.0), "b": np.array([]), "only_sim": np.ones(3)}
    real = {"a": np.arange(0.0, 11.0) + 2.0, "b": np.ones(4)}
    out = compare(sim, real)
    assert set(out) == {"a", "b"}
    a = out["a"]
    assert a["simulated"] == {"p10": 1.0, "p50": 5.0, "p90": 9.0}
    assert a["real"] == {"p10": 3.0, "p50": 7.0, "p90": 11.0}
    assert a["ratio_p50"] == pytest.approx(5 / 7, abs=1e-3)
    assert a["wasserstein"] == pytest.approx(2.0)  # a shift by 2
    assert a["ks"] == pytest.approx(2 / 11, abs=1e-4)
    assert out["b"]["wasserstein"] is None and out["b"]["simulated"]["p50"] is None


def test_fidelity_report_carries_lane_change_rates() -> None:
    measures = window_measures(_windows(), 100.0)
    report = fidelity_report(measures, measures, {"simulated": 0.2, "real": 0.12})
    assert report["lane_changes_per_vehicle"] == {"simulated": 0.2, "real": 0.12}
    assert report["measures"]["speed"]["wasserstein"] == 0.0


def test_direction_balance_counts_both_sides_per_site() -> None:
    from laneintent.evaluation.fidelity import direction_balance

    balance = direction_balance({"us101": (18, 10), "i80": (30, 0)}, {"us101": (5, 8)},
                                {"us101": {"left": 550, "right": 350}})
    assert list(balance) == ["i80", "us101"]
    assert balance["us101"] == {
        "simulated": {"left": 18, "right": 10, "left_per_right": 1.8},
        "real": {"left": 5, "right": 8, "left_per_right": 0.625},
        "target": {"left": 550, "right": 350, "left_per_right": 1.571},
    }
    # No right changes: no ratio; no real sample or target for the site: no entry.
    assert balance["i80"] == {"simulated": {"left": 30, "right": 0, "left_per_right": None}}
    report = fidelity_report(window_measures(_windows(), 100.0),
                             window_measures(_windows(), 100.0), {"simulated": 0.2, "real": 0.1},
                             balance)
    assert report["lane_change_direction"]["us101"]["real"]["right"] == 8


def _two_changes() -> tuple[np.ndarray, ...]:
    """Vehicle 1: 30 frames, right change (lane 1 -> 2) at row 20, moving 0.05 m per frame
    from row 12 on; vehicle 2: 25 frames with frames 8-9 missing, left change (3 -> 2) at its
    frame 15 (row 30 + 13), moving -0.1 m per frame from its frame 10 on."""
    v1_x = np.where(np.arange(30) >= 12, 0.05 * (np.arange(30) - 11), 0.0) + 3.0
    v1 = (np.ones(30, int), np.arange(1, 31), v1_x, np.where(np.arange(30) >= 20, 2, 1))
    frames = np.array([f for f in range(1, 28) if f not in (8, 9)])
    v2_x = 9.0 - 0.1 * np.maximum(frames - 9, 0)
    v2 = (np.full(25, 2), frames, v2_x, np.where(frames >= 15, 2, 3))
    return tuple(np.concatenate([a, b]) for a, b in zip(v1, v2, strict=True))


def test_lane_change_profiles_take_each_events_own_backward_difference() -> None:
    from laneintent.evaluation.fidelity import lane_change_profiles

    offsets = (-1.0, -0.8, -0.5, 0.0, 0.4, 1.0)
    out = lane_change_profiles(*_two_changes(), frozenset(), 5, offsets)
    right, left = out["right"], out["left"]
    assert right.shape == (1, 6) and left.shape == (1, 6)
    # Vehicle 1 crosses at row 20: rows 10 and 12 are before its motion (x[12] - x[11] is the
    # first step), later rows move 0.05 m in 0.1 s; row 30 lies past its track.
    np.testing.assert_allclose(right[0, :5], [0.0, 0.5, 0.5, 0.5, 0.5])
    assert np.isnan(right[0, 5])
    # Vehicle 2 crosses at frame 15 (row 12 of its track, the gap comes first): frames 5 and 7
    # (-1.0, -0.8 s) are still; frame 10 (-0.5 s) has no frame 9 before it: NaN.
    np.testing.assert_allclose(left[0, [0, 1, 3, 4, 5]], [0.0, 0.0, 1.0, 1.0, 1.0])
    assert np.isnan(left[0, 2])


def test_compare_profiles_medians_intervals_and_flags() -> None:
    from laneintent.evaluation.fidelity import compare_profiles

    nan = np.nan
    real = {"left": np.array([[0.1, 0.5], [0.1, 0.7], [0.1, nan]]),
            "right": np.array([[0.3, 0.9]])}
    simulated = {"left": np.array([[0.1, 0.2], [0.1, 0.2]]), "right": np.array([[0.1, 0.9]])}
    out = compare_profiles(simulated, real, resamples=200, level=0.9, seed=0,
                           offsets_s=(-1.0, 0.0))
    left, right, both = out["left"], out["right"], out["both"]
    assert left["real_median"] == [0.1, 0.6] and left["simulated_median"] == [0.1, 0.2]
    assert left["n_observed_real"] == [3, 2] and left["n_events_real"] == 3
    # Every real left event has 0.1 at -1 s: the interval is the point; 0.2 lies below the
    # second offset's resampled medians (0.5, 0.6 or 0.7).
    assert left["real_ci_low"][0] == left["real_ci_high"][0] == 0.1
    assert 0.5 <= left["real_ci_low"][1] <= 0.6 <= left["real_ci_high"][1] <= 0.7
    assert left["outside_s"] == [0.0]
    # One real right event: its values are the interval; 0.1 at -1 s is below 0.3.
    assert right["real_ci_low"] == [0.3, 0.9] and right["outside_s"] == [-1.0]
    assert both["n_events_simulated"] == 3 and both["real_median"] == [0.1, 0.7]
    # A side without real events has no interval and flags nothing.
    empty = compare_profiles(simulated, {"left": np.zeros((0, 2)), "right": real["right"]},
                             resamples=10, level=0.9, seed=0, offsets_s=(-1.0, 0.0))
    assert empty["left"]["real_ci_low"] == [None, None] and empty["left"]["outside_s"] == []


def test_noise_shift_measures_each_variant_against_the_simulated() -> None:
    from laneintent.evaluation.fidelity import noise_shift

    simulated = np.arange(0.0, 11.0)
    out = noise_shift(simulated, {"real": simulated.copy(), "real_noisy": simulated + 2.0,
                                  "real_noisy_smoothed": simulated + 1.0})
    assert list(out) == ["simulated", "real", "real_noisy", "real_noisy_smoothed"]
    assert out["simulated"] == {"p10": 1.0, "p50": 5.0, "p90": 9.0}
    assert "ks_to_simulated" not in out["simulated"]
    assert out["real"]["ks_to_simulated"] == 0.0
    assert out["real_noisy"]["p50"] == 7.0
    assert out["real_noisy"]["ks_to_simulated"] == pytest.approx(2 / 11, abs=1e-4)
    assert out["real_noisy_smoothed"]["p90"] == 10.0
    assert out["real_noisy_smoothed"]["ks_to_simulated"] == pytest.approx(1 / 11, abs=1e-4)


def _moving_vehicles() -> tuple[np.ndarray, ...]:
    """Three vehicles, 30 frames each, 1 m per frame along the road from local_y 0:
    vehicle 1 changes 2 -> 3 at frame 10 (local_y 10) and 3 -> 2 at frame 20 (local_y 20);
    vehicle 2 changes 5 -> 6 at frame 25 (local_y 25); vehicle 3 keeps lane 4, with a
    two-frame flicker into 5 that is not a change."""
    vehicle = np.repeat([1, 2, 3], 30)
    frame = np.tile(np.arange(30), 3)
    local_y = np.tile(np.arange(30, dtype=float), 3)
    lanes = [np.r_[np.full(10, 2), np.full(10, 3), np.full(10, 2)],
             np.r_[np.full(25, 5), np.full(5, 6)],
             np.r_[np.full(14, 4), np.full(2, 5), np.full(14, 4)]]
    return vehicle, frame, np.concatenate(lanes), local_y


def test_lane_change_moves_count_each_move_inside_the_span() -> None:
    from laneintent.evaluation.fidelity import lane_change_moves

    vehicle, frame, lane, local_y = _moving_vehicles()
    assert lane_change_moves(vehicle, frame, lane, local_y, frozenset(), 5) == {
        "2>3": 1, "3>2": 1, "5>6": 1}
    # Only crossings at local_y 15-30: the 3 -> 2 and 5 -> 6 changes.
    assert lane_change_moves(vehicle, frame, lane, local_y, frozenset(), 5, (15.0, 30.0)) == {
        "3>2": 1, "5>6": 1}
    # Entering a ramp (interim lane) is no lane change.
    assert lane_change_moves(vehicle, frame, lane, local_y, frozenset({6}), 5) == {
        "2>3": 1, "3>2": 1}


def test_compare_moves_distance_and_partial_lane_share() -> None:
    from laneintent.evaluation.fidelity import clopper_pearson, compare_moves

    simulated = {"5>6": 6, "6>5": 2, "2>3": 2}
    real = {"2>3": 3, "6>5": 1}
    out = compare_moves(simulated, real, frozenset({6}), 0.95)
    assert out["n_events_simulated"] == 10 and out["n_events_real"] == 4
    assert out["simulated_share"] == {"2>3": 0.2, "5>6": 0.6, "6>5": 0.2}
    assert out["real_events"] == {"2>3": 3, "5>6": 0, "6>5": 1}
    # 0.5 * (|0.2 - 0.75| + |0.6 - 0| + |0.2 - 0.25|) = 0.6
    assert out["total_variation"] == pytest.approx(0.6)
    share = out["partial_lane_share"]
    assert share["simulated"] == 0.8 and share["real"] == 0.25
    low, high = clopper_pearson(1, 4)
    assert (share["real_ci_low"], share["real_ci_high"]) == (round(low, 4), round(high, 4))
    # Identical mixes are 0 apart; no real events leaves distance and share undefined.
    assert compare_moves(real, {"2>3": 6, "6>5": 2}, frozenset({6}), 0.95)[
        "total_variation"] == 0.0
    empty = compare_moves(simulated, {}, frozenset({6}), 0.95)
    assert empty["total_variation"] is None and empty["partial_lane_share"]["real"] is None
    assert "events_per_vehicle_hour" not in out  # only with the vehicle-hours
    # 10 simulated events in 2 h, 4 real in 0.5 h; outside lane 6: 2 and 3.
    rates = compare_moves(simulated, real, frozenset({6}), 0.95, (2.0, 0.5))[
        "events_per_vehicle_hour"]
    assert rates["all"]["simulated"]["rate"] == 5.0 and rates["all"]["real"]["rate"] == 8.0
    outside = rates["outside_partial_lanes"]
    # Garwood's 95 % interval of 2 events is [0.2422, 7.2247]; over 2 h half that.
    assert outside["simulated"] == {"events": 2, "rate": 1.0,
                                    "ci_low": pytest.approx(0.1211, abs=1e-4),
                                    "ci_high": pytest.approx(3.6123, abs=1e-4)}
    assert outside["real"]["rate"] == 6.0 and outside["real"]["events"] == 3
    # Garwood's 95 % interval of 4 events is [1.0899, 10.2416]; over 0.5 h twice that.
    assert rates["all"]["real"]["ci_low"] == pytest.approx(2.1797, abs=1e-4)
    assert rates["all"]["real"]["ci_high"] == pytest.approx(20.4832, abs=1e-4)


def test_poisson_rate_interval_is_garwoods_exact_interval() -> None:
    from laneintent.evaluation.fidelity import poisson_rate_interval

    # Tabulated 95 % limits of a Poisson count: 0 -> [0, 3.689], 1 -> [0.0253, 5.572].
    assert poisson_rate_interval(0, 1.0) == (0.0, pytest.approx(3.6889, abs=1e-4))
    low, high = poisson_rate_interval(1, 2.0)
    assert (low, high) == (pytest.approx(0.02532 / 2, abs=1e-5),
                           pytest.approx(5.5716 / 2, abs=1e-4))
    assert poisson_rate_interval(3, 0.0) is None
    with pytest.raises(ValueError, match="events must be >= 0"):
        poisson_rate_interval(-1, 1.0)


def test_observed_vehicle_hours_count_rows_on_counted_lanes_inside_the_span() -> None:
    from laneintent.evaluation.fidelity import observed_vehicle_hours

    lane_id = np.array([1, 1, 7, 2, 2, 8])
    local_y = np.array([0.0, 100.0, 50.0, 200.0, 300.0, 10.0])
    # Ramps 7 and 8 do not count; 300 m lies outside the span: rows 0, 1 and 3, 0.1 s each.
    assert observed_vehicle_hours(lane_id, local_y, {7, 8}, (0.0, 250.0)) == pytest.approx(
        0.3 / 3600)
    assert observed_vehicle_hours(lane_id, local_y, {7, 8}) == pytest.approx(0.4 / 3600)
    assert observed_vehicle_hours(lane_id, local_y, set()) == pytest.approx(0.6 / 3600)


def test_partial_lanes_are_the_non_ramp_lanes_along_part_of_the_section() -> None:
    from laneintent.data.reference import reference_geometry
    from laneintent.evaluation.fidelity import partial_lanes

    # US-101: lane 6 is the auxiliary lane (157.6-441.5 m); 7 and 8 are ramps.
    assert partial_lanes(reference_geometry()) == frozenset({6})


def test_vehicle_lateral_motion_splits_every_frame_by_its_distance_to_a_change() -> None:
    from laneintent.data.lanechanges import find_lane_changes
    from laneintent.evaluation.fidelity import compare_lateral_motion, vehicle_lateral_motion

    # Vehicle 1: no change, a missing frame (4) and a last row on the ramp (lane 7).
    # Vehicle 2: 0.05 m per frame to the side (0.5 m/s), lane 2 -> 3 at frame 30.
    vehicle = np.r_[np.full(6, 1), np.full(50, 2)]
    frame = np.r_[[0, 1, 2, 3, 5, 6], np.arange(50)]
    local_x = np.r_[[0.0, 0.01, 0.03, 0.03, 0.05, 0.05], 0.05 * np.arange(50)]
    lane = np.r_[[1, 1, 1, 1, 1, 7], np.where(np.arange(50) < 30, 2, 3)]
    local_y = np.r_[np.zeros(6), np.arange(50.0)]
    events = find_lane_changes(vehicle, frame, lane, {7}, 5)
    assert list(events.row) == [36]
    motion = vehicle_lateral_motion(vehicle, frame, local_x, lane, local_y, {7}, events)
    # Vehicle 1: 0.1, 0.2, 0, then 0.02 m over the 0.2 s gap; its first row has no v_y.
    # Vehicle 2: frames 1-9 away, 10-49 within 2 s (20 frames) of frame 30.
    np.testing.assert_allclose(motion["away"], [0.1, 0.2, 0.0, 0.1] + [0.5] * 9, atol=1e-9)
    np.testing.assert_allclose(motion["near"], [0.5] * 40, atol=1e-9)
    inside = vehicle_lateral_motion(vehicle, frame, local_x, lane, local_y, {7}, events,
                                    (0.0, 19.5))
    assert (len(inside["away"]), len(inside["near"])) == (13, 10)
    compared = compare_lateral_motion(motion, inside)
    assert compared["time_share_near_changes"] == {"simulated": round(40 / 53, 4),
                                                   "real": round(10 / 23, 4)}
    assert set(compared["measures"]) == {"abs_v_y_away_from_changes", "abs_v_y_near_changes",
                                         "abs_jump_away_from_changes", "abs_jump_near_changes"}
    # Vehicle 2 drifts steadily (no jump) from frame 9 on, the first with 8 frames before it:
    # 1 away frame (9) and 40 near, 21 of them (9-29) before its crossing at frame 30;
    # vehicle 1 has no frame 8 frames into its track.
    assert (len(motion["jump_away"]), len(motion["jump_near"])) == (1, 40)
    np.testing.assert_allclose(motion["jump_near"], 0.0, atol=1e-9)
    assert motion["jump_counts"].tolist() == [[1, 0, 40, 0, 21, 0, 0]]
    assert compared["measures"]["abs_v_y_near_changes"]["real"]["p50"] == 0.5


def test_lateral_velocity_autocorrelation_pairs_frames_of_one_vehicle_by_lag() -> None:
    from laneintent.data.lanechanges import find_lane_changes
    from laneintent.evaluation.fidelity import (
        AUTOCORRELATION_LAGS_S,
        compare_lateral_motion,
        pooled_autocorrelation,
        vehicle_lateral_motion,
    )

    assert AUTOCORRELATION_LAGS_S == (0.1, 0.2, 0.3, 0.5, 1.0)
    # Vehicle 1: v_y = +1, -1, +1, ... m/s over rows 1-10 (a zigzag of 0.1 m per frame).
    # Vehicle 2: frames 0, 1, 2, 4, 5; v_y 1, 2, 0.5 (over the 0.2 s gap), 3.
    vehicle = np.r_[np.full(11, 1), np.full(5, 2)]
    frame = np.r_[np.arange(11), [0, 1, 2, 4, 5]]
    local_x = np.r_[np.r_[0.0, np.cumsum(np.tile([0.1, -0.1], 5))], [0.0, 0.1, 0.3, 0.4, 0.7]]
    lane = np.ones(16, dtype=int)
    events = find_lane_changes(vehicle, frame, lane, set(), 5)
    sums = vehicle_lateral_motion(vehicle, frame, local_x, lane, np.zeros(16), set(),
                                  events)["lag_sums"]
    assert sums.shape == (2, 5, 6)
    # Vehicle 1, lag 0.1 s: 9 pairs (+1, -1) or (-1, +1): sum a = 1, sum b = -1, sum ab = -9.
    np.testing.assert_allclose(sums[0, 0], [9, 1, -1, 9, 9, -9], atol=1e-9)
    np.testing.assert_allclose(sums[0, :4, 0], [9, 8, 7, 5])
    assert sums[0, 4, 0] == 0  # lag 1 s: row 0 has no v_y, so no pair
    # Vehicle 2, lag 0.1 s: (1, 2) and (0.5, 3); rows 2 -> 3 are two frames apart, left out.
    np.testing.assert_allclose(sums[1, 0], [2, 1.5, 5, 1.25, 13, 3.5], atol=1e-9)
    assert not sums[1, 1:, 0].any()  # lag 0.2 s: rows 2 apart are 3 frames apart here
    # Vehicle 1 alone: -1, +1, -1, -1 (odd lags of a zigzag anti-correlate), no pair at 1 s.
    np.testing.assert_allclose(pooled_autocorrelation(sums[:1])[:4], [-1, 1, -1, -1],
                               atol=1e-9)
    assert np.isnan(pooled_autocorrelation(sums[:1])[4])
    assert pooled_autocorrelation(sums[1:])[0] == pytest.approx(-1.0)  # two points, opposed
    # Both pooled at lag 0.1 s: n 11, sums a 2.5, b 4, aa 10.25, bb 22, ab -5.5.
    expected = (11 * -5.5 - 2.5 * 4) / np.sqrt((11 * 10.25 - 2.5**2) * (11 * 22 - 4**2))
    constant = sums.copy()
    constant[1, 0] = [2, 1.5, 4, 1.25, 8, 3]  # b = (2, 2): no correlation defined
    assert np.isnan(pooled_autocorrelation(constant[1:])[0])
    assert pooled_autocorrelation(sums)[0] == pytest.approx(expected)
    motion = {"away": np.ones(3), "near": np.ones(1), "lag_sums": sums,
              "jump_away": np.zeros(3), "jump_near": np.zeros(1),
              "jump_counts": np.array([[3, 0, 1, 0, 0, 0, 0]])}
    compared = compare_lateral_motion(motion, motion, resamples=200)["v_y_autocorrelation_away"]
    assert compared["simulated"][0] == compared["real"][0] == round(expected, 4)
    assert compared["n_vehicles"] == {"simulated": 2, "real": 2}
    # Resampling the two real vehicles: either alone (-1) or both; the interval spans them.
    assert compared["real_ci_low"][0] == -1.0
    assert compared["real_ci_high"][0] == pytest.approx(round(expected, 4), abs=1e-4)


def test_lateral_jumps_against_the_frames_before_and_their_shares() -> None:
    from laneintent.data.lanechanges import find_lane_changes
    from laneintent.evaluation.fidelity import (
        JUMP_STEP_FRAMES,
        JUMP_STEPS,
        JUMP_THRESHOLD_M_S,
        compare_lateral_motion,
        vehicle_lateral_motion,
    )

    assert (JUMP_STEP_FRAMES, JUMP_STEPS, JUMP_THRESHOLD_M_S) == (2, 4, 0.5)
    # Vehicle 1, frames 0-11: still, a 0.08 m bump at frame 9 (v_y +0.8, then -0.8 at 10),
    # still again. Jumps from frame 9 on: +0.8 (frames 1-7 still), -0.8, then 0 - 0.8 / 4.
    # Vehicle 2, frames 0-9 without frame 5: frame 9 needs 7 and 5, so it has no jump.
    vehicle = np.r_[np.full(12, 1), np.full(9, 2)]
    frame = np.r_[np.arange(12), [0, 1, 2, 3, 4, 6, 7, 8, 9]]
    local_x = np.r_[[0.0] * 9 + [0.08, 0.0, 0.0], 0.1 * np.arange(9)]
    lane = np.ones(21, dtype=int)
    events = find_lane_changes(vehicle, frame, lane, set(), 5)
    motion = vehicle_lateral_motion(vehicle, frame, local_x, lane, np.zeros(21), set(), events)
    np.testing.assert_allclose(motion["jump_away"], [0.8, 0.8, 0.2], atol=1e-9)
    assert len(motion["jump_near"]) == 0
    assert motion["jump_counts"].tolist() == [[3, 2, 0, 0, 0, 0, 0]]
    # Frames near a change count apart: vehicle 1 changes lane at frame 10, to the right; its
    # frame 9, the one before the crossing with a jump, jumps +0.8 m/s: toward the new lane.
    lane_change = np.r_[[1] * 10 + [2] * 2, np.ones(9, dtype=int)]
    changing = vehicle_lateral_motion(vehicle, frame, local_x, lane_change, np.zeros(21),
                                      set(), find_lane_changes(vehicle, frame, lane_change,
                                                               set(), 2))
    np.testing.assert_allclose(changing["jump_near"], [0.8, 0.8, 0.2], atol=1e-9)
    assert changing["jump_counts"].tolist() == [[0, 0, 3, 2, 1, 1, 0]]
    # The same bump before a change to the left: against the new lane.
    lane_left = np.r_[[2] * 10 + [1] * 2, np.ones(9, dtype=int)]
    left = vehicle_lateral_motion(vehicle, frame, local_x, lane_left, np.zeros(21), set(),
                                  find_lane_changes(vehicle, frame, lane_left, set(), 2))
    assert left["jump_counts"].tolist() == [[0, 0, 3, 2, 1, 0, 1]]
    # Shares pooled over vehicles; the real interval resamples vehicles: one of them alone
    # (away 1/4 or 3/4) or both (4/8).
    simulated = {**motion, "jump_counts": np.array([[4, 1, 2, 2, 4, 1, 2],
                                                    [4, 3, 0, 0, 0, 0, 0]])}
    jump = compare_lateral_motion(simulated, simulated, resamples=400)["jump_share"]
    assert (jump["threshold_m_s"], jump["before_change_s"]) == (0.5, 4.0)
    assert jump["simulated"] == jump["real"] == {
        "away": 0.5, "near": 1.0, "before_change_toward": 0.25, "before_change_against": 0.5}
    assert jump["real_ci_low"] == {"away": 0.25, "near": 1.0, "before_change_toward": 0.25,
                                   "before_change_against": 0.5}
    assert jump["real_ci_high"]["away"] == 0.75
