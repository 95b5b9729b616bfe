"""The operating curve: the live announcer replayed over a window stream, measured as live."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.evaluation.operating import (
    WindowStream,
    announce_stream,
    best_point,
    operating_curve,
    operating_point,
    stream_crossings,
)

HORIZON = 40


def _stream() -> WindowStream:
    """Vehicle "a": LK windows at frames 1-40, LCL windows at 60-99 before a crossing at 100,
    p_LCL = 0.9 from frame 80 (TTLC 2.0 s) on. Vehicle "b": LK at frames 1-100 with p_LCR = 0.8
    at frames 10-12, 50 and 95 (unresolved: "b" is last seen at frame 100 < 95 + 40)."""
    frames_a = np.r_[np.arange(1, 41), np.arange(60, 100)]
    labels_a = np.r_[np.full(40, LK), np.full(40, LCL)]
    ttlc_a = np.where(labels_a == LCL, (100 - frames_a) / 10, 6.0)
    proba_a = np.tile([0.1, 0.8, 0.1], (80, 1))
    proba_a[frames_a >= 80] = [0.9, 0.05, 0.05]
    frames_b = np.arange(1, 101)
    proba_b = np.tile([0.1, 0.8, 0.1], (100, 1))
    proba_b[np.isin(frames_b, [10, 11, 12, 50, 95])] = [0.1, 0.1, 0.8]
    return WindowStream(
        vehicle=np.r_[np.full(80, "us101/x/7"), np.full(100, "us101/x/9")],
        frame=np.r_[frames_a, frames_b], label=np.r_[labels_a, np.full(100, LK)],
        ttlc=np.r_[ttlc_a, np.full(100, 6.0)], proba=np.r_[proba_a, proba_b])


def test_crossings_are_the_labelled_changes_with_their_previous_one() -> None:
    # Vehicle 3: LCR windows naming frame 50 (frames 45, 48) and LCL ones naming frame 90.
    crossings = stream_crossings(np.array([3, 3, 3, 1]), np.array([45, 48, 80, 10]),
                                 np.array([LCR, LCR, LCL, LK]), np.array([0.5, 0.2, 1.0, 6.0]))
    assert crossings.vehicle.tolist() == [3, 3]
    assert crossings.frame.tolist() == [50, 90]
    assert crossings.side.tolist() == [LCR, LCL]
    assert crossings.previous_frame[1] == 50 and crossings.previous_frame[0] < -10**9


def test_announcer_states_by_hand() -> None:
    stream = _stream()
    codes = stream.codes()
    state = announce_stream(codes, stream.frame, stream.proba, 0.5, 3)
    b = codes == 1
    assert np.flatnonzero(state[b] == LCR).tolist() == [11]  # frame 12, the third step
    a = codes == 0
    assert stream.frame[a][state[a] == LCL].min() == 82


@pytest.mark.parametrize(("k", "alarms", "lead_2s", "median_lead"), [
    (1, 2, 1.0, 2.0),   # frames 10-12 and 50 of "b"; "a" announced at TTLC 2.0 s
    (3, 1, 0.0, 1.8),   # only 10-12 lasts 3 steps; "a" from frame 82, TTLC 1.8 s
])
def test_operating_point_by_hand(k: int, alarms: int, lead_2s: float,
                                 median_lead: float) -> None:
    point = operating_point(_stream(), 0.5, k, horizon_frames=HORIZON, bootstrap_resamples=50)
    assert point["threshold"] == 0.5 and point["consecutive_steps"] == k
    assert point["lane_changes_scored"] == 1 and point["lane_changes_announced"] == 1
    assert point["false_alarms"] == alarms
    # 180 windows of 0.1 s = 0.005 vehicle-hours.
    assert point["vehicle_hours"] == 0.005
    assert point["false_alarms_per_vehicle_hour"] == alarms / 0.005
    unresolved = 1 if k == 1 else 0
    assert point["announcements_unresolved"] == unresolved
    assert point["false_alarms_per_vehicle_hour_upper"] == (alarms + unresolved) / 0.005
    assert point["announced_lead_ge"] == {"1s": 1.0, "2s": lead_2s}
    assert point["median_lead_s"] == median_lead
    rate = point["bootstrap"]["false_alarms_per_vehicle_hour"]
    assert rate["low"] <= alarms / 0.005 <= rate["high"]


def test_a_high_threshold_announces_nothing() -> None:
    point = operating_point(_stream(), 0.95, 1, horizon_frames=HORIZON, bootstrap_resamples=20)
    assert point["false_alarms"] == 0 and point["lane_changes_announced"] == 0
    assert point["announced_lead_ge"] == {"1s": 0.0, "2s": 0.0}
    assert point["bootstrap"]["false_alarms_per_vehicle_hour"] == {"low": 0.0, "high": 0.0}


def test_curve_order_and_best_point() -> None:
    curve = operating_curve(_stream(), [0.5, 0.85], [1, 3], horizon_frames=HORIZON,
                            bootstrap_resamples=20)
    assert [(p["consecutive_steps"], p["threshold"]) for p in curve] == [
        (1, 0.5), (1, 0.85), (3, 0.5), (3, 0.85)]
    # At 0.85 only "a" (p = 0.9) is announced: no false alarm, announced >= 1 s.
    assert best_point(curve, max_false_alarms_per_vehicle_hour=10)["threshold"] == 0.85
    assert best_point(curve, max_false_alarms_per_vehicle_hour=500)["consecutive_steps"] == 1
    at_2s = best_point(curve, max_false_alarms_per_vehicle_hour=10, lead_s=2.0)
    assert (at_2s["consecutive_steps"], at_2s["threshold"]) == (1, 0.85)  # 3 steps: 1.8 s
    # Only the measured leads (lead_thresholds_s, here 1 s and 2 s) can be asked for.
    assert best_point(curve, max_false_alarms_per_vehicle_hour=10, lead_s=3.0) is None
    assert best_point([], max_false_alarms_per_vehicle_hour=10) is None


def test_stream_shapes_are_checked() -> None:
    with pytest.raises(ValueError, match=r"proba must have shape \(2, 3\)"):
        WindowStream(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((2, 2)))


def test_announce_stream_is_the_announcer_updated_frame_by_frame() -> None:
    # Random probabilities of 30 vehicles over 200 frames with gaps (a gap resets a count):
    # the vectorised replay must give the live Announcer's state at every window.
    import itertools

    from laneintent.live.announcer import Announcer

    rng = np.random.default_rng(5)
    vehicle = np.repeat(np.arange(30), 200)
    frame = np.tile(np.arange(1, 201), 30)
    keep = rng.random(len(vehicle)) > 0.1
    vehicle, frame = vehicle[keep], frame[keep]
    proba = rng.dirichlet([1.0, 1.0, 1.0], size=len(vehicle))
    shuffle = rng.permutation(len(vehicle))
    vehicle, frame, proba = vehicle[shuffle], frame[shuffle], proba[shuffle]
    for threshold, k in ((0.4, 1), (0.5, 3), (0.3, 2), (0.6, 5)):
        expected = np.full(len(vehicle), LK, dtype=np.int8)
        announcer = Announcer(threshold, k)
        order = np.lexsort((vehicle, frame))
        bounds = np.flatnonzero(np.r_[True, np.diff(frame[order]) != 0, True])
        for lo, hi in itertools.pairwise(bounds):
            rows = order[lo:hi]
            expected[rows] = announcer.update(int(frame[rows[0]]), vehicle[rows], proba[rows])[0]
        state = announce_stream(vehicle, frame, proba, threshold, k)
        assert (expected != LK).sum() > 0
        np.testing.assert_array_equal(state, expected)


def test_crossings_of_several_vehicles_keep_each_vehicle_s_previous_crossing() -> None:
    # Vehicle 1: one change (frame 30). Vehicle 2: three (frames 20, 60, 90), vehicle 4: one.
    # Rows out of order, float frames and codes (as read from a CSV): the same crossings.
    vehicle = np.array([2, 1, 2, 4, 2, 2], dtype=float)
    frame = np.array([55.0, 25.0, 10.0, 70.0, 80.0, 59.0])
    label = np.array([LCL, LCR, LCR, LCL, LCR, LCL])
    ttlc = np.array([0.5, 0.5, 1.0, 2.0, 1.0, 0.1])
    crossings = stream_crossings(vehicle, frame, label, ttlc)
    assert crossings.vehicle.tolist() == [1, 2, 2, 2, 4]
    assert crossings.frame.tolist() == [30, 20, 60, 90, 90]
    assert crossings.side.tolist() == [LCR, LCR, LCL, LCR, LCL]
    sentinel = np.iinfo(np.int64).min // 2
    assert crossings.previous_frame.tolist() == [sentinel, sentinel, 20, 60, sentinel]
    for array in (crossings.vehicle, crossings.frame, crossings.previous_frame):
        assert array.dtype == np.int64
    assert crossings.side.dtype == np.int8


def test_a_stream_without_lane_changes_has_no_crossings_and_only_false_alarms() -> None:
    crossings = stream_crossings(np.array([0, 0]), np.array([5, 6]), np.array([LK, LK]),
                                 np.array([6.0, 6.0]))
    assert len(crossings) == 0
    for array in (crossings.vehicle, crossings.frame, crossings.side, crossings.previous_frame):
        assert array.shape == (0,)
    assert crossings.side.dtype == np.int8 and crossings.frame.dtype == np.int64
    # Vehicle "b" of the hand-made stream alone: LK windows only, p_LCR 0.8 at 10-12, 50, 95.
    full = _stream()
    b = full.vehicle == "us101/x/9"
    stream = WindowStream(full.vehicle[b], full.frame[b], full.label[b], full.ttlc[b],
                          full.proba[b])
    point = operating_point(stream, 0.5, 1, horizon_frames=HORIZON, bootstrap_resamples=20)
    assert point["lane_changes_scored"] == 0 and point["lane_changes_announced"] == 0
    assert point["false_alarms"] == 2 and point["announcements_unresolved"] == 1
    # 100 windows of 0.1 s: 10 s, 1/360 vehicle-hours (rounded to 6 places); 2 per 10 s.
    assert point["vehicle_hours"] == 0.002778
    assert point["false_alarms_per_vehicle_hour"] == pytest.approx(720.0, abs=1e-3)


def test_the_threshold_is_inclusive_and_a_tie_goes_left() -> None:
    # As the live Announcer: p >= threshold counts, and with both sides reached at equal
    # probability the announcement is LCL.
    vehicle = np.zeros(4, dtype=np.int64)
    frame = np.arange(1, 5)
    proba = np.array([[0.5, 0.3, 0.2],     # p_LCL exactly at the threshold
                      [0.2, 0.3, 0.5],     # p_LCR exactly at it
                      [0.45, 0.1, 0.45],   # both at 0.45 >= 0.4: a tie
                      [0.1, 0.8, 0.1]])
    state = announce_stream(vehicle, frame, proba, 0.5, 1)
    assert state.tolist() == [LCL, LCR, LK, LK]
    assert state.dtype == np.int8
    assert announce_stream(vehicle, frame, proba, 0.4, 1).tolist() == [LCL, LCR, LCL, LK]
    # Float ids and frames (as read from a CSV) are the same stream.
    np.testing.assert_array_equal(
        announce_stream(vehicle.astype(float), frame.astype(float), proba.tolist(), 0.4, 1),
        [LCL, LCR, LCL, LK])


def test_stream_row_counts_are_checked_by_name() -> None:
    with pytest.raises(ValueError, match=r"^frame has 1 rows, vehicle 2$"):
        WindowStream(np.zeros(2), np.zeros(1), np.zeros(2), np.zeros(2), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"^ttlc has 3 rows, vehicle 2$"):
        WindowStream(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(3), np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"^proba must have shape \(2, 3\), got \(2, 2\)$"):
        WindowStream(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros((2, 2)))


def test_float32_probabilities_are_compared_in_float64_as_the_live_announcer_does() -> None:
    # float32(0.9) is 0.89999998: below 0.9 in float64, where the live Announcer compares
    # (a float32 comparison would count it as reaching the threshold).
    from laneintent.live.announcer import Announcer

    proba = np.array([[0.9, 0.05, 0.05], [0.05, 0.05, 0.9]], dtype=np.float32)
    vehicle, frame = np.array([0, 1]), np.array([7, 7])
    live = Announcer(0.9, 1).update(7, vehicle, proba)[0]
    assert live.tolist() == [LK, LK]
    np.testing.assert_array_equal(announce_stream(vehicle, frame, proba, 0.9, 1), live)
    assert announce_stream(vehicle, frame, proba, 0.8999, 1).tolist() == [LCL, LCR]


def _lk_only(n_windows: int, alarm_frames: list[int]) -> WindowStream:
    """One vehicle's LK windows at frames 1 … n, p_LCR = 0.8 at ``alarm_frames``."""
    frames = np.arange(1, n_windows + 1)
    proba = np.tile([0.1, 0.8, 0.1], (n_windows, 1))
    proba[np.isin(frames, alarm_frames)] = [0.1, 0.1, 0.8]
    return WindowStream(np.full(n_windows, "v"), frames, np.full(n_windows, LK),
                        np.full(n_windows, 6.0), proba)


def test_the_upper_false_alarm_rate_is_rounded_to_three_places() -> None:
    # 7 windows = 0.7 s = 1/5142.857… h; the one announcement (frame 3) is unresolved.
    point = operating_point(_lk_only(7, [3]), 0.5, 1, horizon_frames=HORIZON,
                            bootstrap_resamples=0)
    assert point["false_alarms"] == 0 and point["announcements_unresolved"] == 1
    assert point["false_alarms_per_vehicle_hour_upper"] == 5142.857


def test_an_empty_stream_has_no_rates() -> None:
    empty = WindowStream(np.zeros(0, dtype=object), np.zeros(0, dtype=np.int64),
                         np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros((0, 3)))
    point = operating_point(empty, 0.5, 1, horizon_frames=HORIZON, bootstrap_resamples=20)
    assert point["lane_changes_scored"] == 0 and point["false_alarms"] == 0
    assert point["vehicle_hours"] == 0.0
    assert point["false_alarms_per_vehicle_hour"] is None
    assert point["false_alarms_per_vehicle_hour_upper"] is None
    assert "false_alarms_per_vehicle_hour" not in point["bootstrap"]


@pytest.mark.parametrize("resamples", [0, 1, 30])
def test_the_false_alarm_interval_is_there_iff_resampling(resamples: int) -> None:
    point = operating_point(_stream(), 0.5, 1, horizon_frames=HORIZON,
                            bootstrap_resamples=resamples)
    has = "false_alarms_per_vehicle_hour" in (point.get("bootstrap") or {})
    assert has == (resamples > 0)


def test_default_resampling_is_1000_draws_seeded_by_0() -> None:
    # "a" of the hand-made stream and 12 lane keepers with 0-3 false alarms each: intervals
    # that move with the seed and the number of draws.
    full = _stream()
    a = full.vehicle == "us101/x/7"
    keepers = [_lk_only(100, [10, 30, 50][:i % 4]) for i in range(12)]
    stream = WindowStream(
        np.r_[full.vehicle[a], np.repeat([f"k{i}" for i in range(12)], 100)],
        np.concatenate([full.frame[a], *[k.frame for k in keepers]]),
        np.concatenate([full.label[a], *[k.label for k in keepers]]),
        np.concatenate([full.ttlc[a], *[k.ttlc for k in keepers]]),
        np.concatenate([full.proba[a], *[k.proba for k in keepers]]))
    default = operating_point(stream, 0.5, 1, horizon_frames=HORIZON)
    assert default == operating_point(stream, 0.5, 1, horizon_frames=HORIZON,
                                      bootstrap_resamples=1000, seed=0)
    assert default != operating_point(stream, 0.5, 1, horizon_frames=HORIZON,
                                      bootstrap_resamples=1000, seed=1)
    assert default != operating_point(stream, 0.5, 1, horizon_frames=HORIZON,
                                      bootstrap_resamples=1001, seed=0)


def test_a_vehicle_is_tracked_to_its_own_crossing_not_to_another_s() -> None:
    # "a" changes lanes at frame 200 (its windows end at 199); "b" is last seen at 100, so its
    # announcement at 95 stays unresolved: another vehicle's late crossing does not extend it.
    full = _stream()
    a = full.vehicle == "us101/x/7"
    frame = np.where(a, full.frame + 100, full.frame)
    ttlc = np.where(a & (full.label == LCL), (200 - frame) / 10, full.ttlc)
    late = WindowStream(full.vehicle, frame, full.label, ttlc, full.proba)
    point = operating_point(late, 0.5, 1, horizon_frames=HORIZON, bootstrap_resamples=0)
    assert point["lane_changes_announced"] == 1
    assert point["false_alarms"] == 2 and point["announcements_unresolved"] == 1


def _point(false_alarms: float, at_1s: float, at_2s: float) -> dict:
    return {"false_alarms_per_vehicle_hour": false_alarms,
            "announced_lead_ge": {"1s": at_1s, "2s": at_2s}}


def test_best_point_defaults_to_10_false_alarms_and_1_s() -> None:
    over_ten = [_point(10.5, 0.9, 0.1), _point(5.0, 0.5, 0.8)]
    assert best_point(over_ten) is over_ten[1]  # 10.5 per hour is over the default cap
    assert best_point(over_ten, max_false_alarms_per_vehicle_hour=11.0) is over_ten[0]
    by_lead = [_point(5.0, 0.9, 0.1), _point(6.0, 0.5, 0.8)]
    assert best_point(by_lead) is by_lead[0]  # the 1 s share decides by default
    assert best_point(by_lead, lead_s=2.0) is by_lead[1]
    # A tie on the share goes to fewer false alarms, then to the earlier point.
    ties = [_point(6.0, 0.5, 0.0), _point(4.0, 0.5, 0.0), _point(4.0, 0.5, 0.3)]
    assert best_point(ties) is ties[1]


def test_curve_rows_and_their_csv(tmp_path) -> None:
    import csv

    from laneintent.evaluation.operating import CURVE_COLUMNS, curve_rows, write_rows

    points = [{"consecutive_steps": 1, "threshold": 0.5, "false_alarms_per_vehicle_hour": 400.0,
               "announced_lead_ge": {"1s": 1.0, "2s": 0.5}},
              {"consecutive_steps": 3, "threshold": 0.9, "false_alarms_per_vehicle_hour": None,
               "announced_lead_ge": {"1s": None}}]
    rows = curve_rows(points, "sim")
    assert rows == [
        {"source": "sim", "curve": "sim, 1 step", "consecutive_steps": 1, "threshold": 0.5,
         "false_alarms_per_vehicle_hour": 400.0, "announced_lead_ge_1s": 1.0,
         "announced_lead_ge_2s": 0.5},
        {"source": "sim", "curve": "sim, 3 steps", "consecutive_steps": 3, "threshold": 0.9,
         "false_alarms_per_vehicle_hour": None, "announced_lead_ge_1s": None,
         "announced_lead_ge_2s": None}]
    assert list(rows[0]) == list(CURVE_COLUMNS)
    assert curve_rows([{**points[0], "consecutive_steps": 2}], "real")[0]["curve"] == \
        "real, 2 steps"
    path = tmp_path / "plots" / "curve.csv"
    write_rows(rows, CURVE_COLUMNS, path)
    text = path.read_text()
    assert text.splitlines()[0] == ",".join(CURVE_COLUMNS)
    assert text.splitlines()[1] == "sim,\"sim, 1 step\",1,0.5,400.0,1.0,0.5"
    assert text.splitlines()[2] == "sim,\"sim, 3 steps\",3,0.9,,,"
    assert text.endswith("\n") and b"\r" not in path.read_bytes()  # Unix line ends
    assert list(csv.DictReader(text.splitlines()))[1]["threshold"] == "0.9"
    write_rows([], CURVE_COLUMNS, path)  # no rows: the header alone
    assert path.read_text() == ",".join(CURVE_COLUMNS) + "\n"
