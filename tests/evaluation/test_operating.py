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
