"""Announcements matched to crossings on a hand-built run with known lead times and false alarms."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.live.events import (
    crossing_outcomes,
    find_crossings,
    find_episodes,
    lead_histogram,
    lead_time_summary,
    match_episodes,
)

HORIZON = 40


def _lanes() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vehicle 1: lane 3 → 2 at frame 100 (a 2-frame flicker into lane 1 at 120) → 3 at 150.
    Vehicle 2: 2 → 3 at 200. Vehicle 3 keeps lane 2. Vehicle 4: 4 → 5 at 400."""
    parts = []
    f1 = np.arange(40, 161)
    lane1 = np.where(f1 < 100, 3, np.where(f1 < 150, 2, 3))
    lane1[(f1 == 120) | (f1 == 121)] = 1
    parts.append((1, f1, lane1))
    f2 = np.arange(170, 231)
    parts.append((2, f2, np.where(f2 < 200, 2, 3)))
    parts.append((3, np.arange(290, 321), np.full(31, 2)))
    f4 = np.arange(380, 421)
    parts.append((4, f4, np.where(f4 < 400, 4, 5)))
    vehicle = np.concatenate([np.full(len(f), v) for v, f, _ in parts])
    frame = np.concatenate([f for _, f, _ in parts])
    lane = np.concatenate([lane for _, _, lane in parts])
    return vehicle, frame, lane


def _scored() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Announcer states: vehicle 1 scored 50..160, vehicle 2 180..199, vehicle 3 290..320."""
    rows = []
    for f in range(50, 161):
        state = LK
        if 52 <= f <= 55:
            state = LCR  # nothing to the right follows within 4 s: a false alarm
        elif 70 <= f <= 99:
            state = LCL  # 3.0 s before the left change, steadily
        elif 135 <= f <= 140 or 145 <= f <= 149:
            state = LCR  # 1.5 s first, continuous only from 0.5 s
        rows.append((1, f, state))
    rows += [(2, f, LCL if 185 <= f <= 187 else LK) for f in range(180, 200)]
    rows += [(3, f, LCL if 300 <= f <= 305 else LK) for f in range(290, 321)]
    vehicle, frame, state = (np.array(c) for c in zip(*rows, strict=True))
    return vehicle, frame, state.astype(np.int8)


def test_crossings_are_the_settled_lane_changes_with_their_previous_crossing() -> None:
    crossings = find_crossings(*_lanes(), interim_lanes=frozenset({7, 8}), min_dwell_frames=5)
    assert crossings.vehicle.tolist() == [1, 1, 2, 4]
    assert crossings.frame.tolist() == [100, 150, 200, 400]
    assert crossings.side.tolist() == [LCL, LCR, LCR, LCR]
    assert crossings.previous_frame[1] == 100
    assert (crossings.previous_frame[[0, 2, 3]] < -1e9).all()


def test_lead_times_and_false_alarms_of_a_hand_built_run() -> None:
    vehicle, frame, lane = _lanes()
    crossings = find_crossings(vehicle, frame, lane, frozenset({7, 8}), 5)
    s_vehicle, s_frame, s_state = _scored()
    outcomes = crossing_outcomes(crossings, s_vehicle, s_frame, s_state, HORIZON)
    # Vehicle 4's change has no scored step: not scored. Event keys index the crossings.
    assert outcomes.event.tolist() == [0, 1, 2]
    assert outcomes.first_flag_s.tolist() == pytest.approx([3.0, 1.5, 0.0])
    assert outcomes.lead_s.tolist() == pytest.approx([3.0, 0.5, 0.0])
    # Vehicle 2 was scored from frame 180 on: seen 2 s before its change.
    assert outcomes.observed_s.tolist() == pytest.approx([4.0, 4.0, 2.0])

    episodes = find_episodes(s_vehicle, s_frame, s_state)
    assert list(zip(episodes.vehicle.tolist(), episodes.first.tolist(),
                    episodes.last.tolist(), strict=True)) == [
        (1, 52, 55), (1, 70, 99), (1, 135, 140), (1, 145, 149), (2, 185, 187), (3, 300, 305)]
    last_tracked = np.zeros(5, dtype=np.int64)
    np.maximum.at(last_tracked, vehicle, frame)
    matches = match_episodes(episodes, crossings, last_tracked, HORIZON)
    assert matches.matched.tolist() == [False, True, True, True, False, False]
    # Vehicle 3 leaves at 320, before 4 s after its announcement at 300: not checkable.
    assert matches.resolved.tolist() == [True, True, True, True, True, False]
    assert matches.false_alarms == 2 and matches.unresolved == 1

    summary = lead_time_summary(outcomes, len(crossings), matches, vehicle_hours=0.5,
                                lead_thresholds_s=(1.0, 2.0), bootstrap_resamples=50,
                                bootstrap_level=0.9, seed=0)
    assert summary["lane_changes_seen"] == 4
    assert summary["lane_changes_scored"] == 3
    assert summary["lane_changes_announced"] == 2
    assert summary["announced_lead_ge"] == {"1s": pytest.approx(2 / 3, abs=1e-4),
                                            "2s": pytest.approx(1 / 3, abs=1e-4)}
    assert summary["median_lead_s"] == 1.5
    assert summary["median_lead_s_announced"] == 2.25
    assert summary["median_continuous_lead_s"] == 0.5
    assert summary["false_alarms_per_vehicle_hour"] == 4.0
    interval = summary["bootstrap"]["median_lead_s"]
    assert 0.0 <= interval["low"] <= 1.5 <= interval["high"] <= 3.0

    histogram = lead_histogram(outcomes, bin_s=0.5, horizon_s=4.0)
    assert [row["lead_s"] for row in histogram] == [0.5 * k for k in range(8)]
    assert [row["crossings"] for row in histogram] == [0, 0, 0, 1, 0, 0, 1, 0]


def test_a_full_horizon_lead_falls_in_the_last_bin() -> None:
    from laneintent.evaluation.events import EventOutcomes

    outcomes = EventOutcomes(*(np.array(v) for v in (
        [0, 1], [1, 2], [0, 2], [40, 40], [4.0, 0.1], [4.0, 0.1], [4.0, 4.0])))
    histogram = lead_histogram(outcomes, bin_s=1.0, horizon_s=4.0)
    assert [row["crossings"] for row in histogram] == [1, 0, 0, 1]


def _outcomes(first_flag_s: list[float], observed_s: list[float], lead_s: list[float],
              vehicle: list[int]):
    from laneintent.evaluation.events import EventOutcomes

    n = len(first_flag_s)
    return EventOutcomes(np.arange(n), np.asarray(vehicle), np.full(n, LCL), np.full(n, 10),
                         np.asarray(first_flag_s, dtype=float), np.asarray(lead_s, dtype=float),
                         np.asarray(observed_s, dtype=float))


def test_the_summary_by_hand_every_key() -> None:
    from laneintent.evaluation.events import event_bootstrap
    from laneintent.evaluation.metrics import bootstrap_interval
    from laneintent.live.events import EpisodeMatches

    # Four events of three vehicles: first flagged 0.5 s (announced, though under 1 s), 2.0,
    # 0 (never) and 3.0 s ahead; observed 1.5 s (not >= 2 s), 4, 4 and 2.0 s exactly.
    outcomes = _outcomes([0.5, 2.0, 0.0, 3.0], [1.5, 4.0, 4.0, 2.0], [0.5, 1.0, 0.0, 3.0],
                         [0, 1, 1, 2])
    matches = EpisodeMatches(np.array([True, True, False, False, False, True]),
                             np.array([True, True, True, True, False, True]))
    summary = lead_time_summary(outcomes, 5, matches, vehicle_hours=0.7,
                                lead_thresholds_s=(1.0, 2.0), bootstrap_resamples=40,
                                bootstrap_level=0.8, seed=3)
    intervals = summary.pop("bootstrap")
    assert summary == {
        "lane_changes_seen": 5, "lane_changes_scored": 4, "lane_changes_announced": 3,
        # >= 1 s: 3 observed that long (1.5, 4, 4... and 2.0), flagged by then: 2.0, 3.0 of 4.
        "announced_lead_ge": {"1s": 0.5, "2s": 0.6667},
        "observed_lead_ge": {"1s": 4, "2s": 3},
        "median_lead_s": 1.25, "median_lead_s_announced": 2.0,
        "median_continuous_lead_s": 0.75,
        "announcements": 6, "false_alarms": 2, "announcements_unresolved": 1,
        "vehicle_hours": 0.7, "false_alarms_per_vehicle_hour": 2.857}
    # The intervals: the median lead with seed, the event shares with seed + 1, renamed.
    from laneintent.evaluation.events import weighted_median

    median = bootstrap_interval(lambda w: weighted_median(outcomes.first_flag_s, w),
                                outcomes.vehicle, n_resamples=40, level=0.8, seed=3)
    shares = event_bootstrap(outcomes, (1.0, 2.0), n_resamples=40, level=0.8, seed=4)
    expected = {"median_lead_s": median,
                "median_continuous_lead_s": shares["median_lead_s"],
                "announced_lead_ge_1s": shares["flagged_ttlc_ge_1s"],
                "announced_lead_ge_2s": shares["flagged_ttlc_ge_2s"]}
    assert set(intervals) == set(expected)
    for key, values in expected.items():
        assert intervals[key] == {"low": round(values["low"], 4),
                                  "high": round(values["high"], 4)}, key
    # Vehicle-hours keep 6 places; no hours, no rate.
    odd = lead_time_summary(outcomes, 5, matches, vehicle_hours=0.123456789,
                            lead_thresholds_s=(1.0,), bootstrap_resamples=0,
                            bootstrap_level=0.8, seed=3)
    assert odd["vehicle_hours"] == 0.123457 and odd["bootstrap"] == {}
    assert lead_time_summary(outcomes, 5, matches, vehicle_hours=0.0, lead_thresholds_s=(1.0,),
                             bootstrap_resamples=0, bootstrap_level=0.8,
                             seed=3)["false_alarms_per_vehicle_hour"] is None


@pytest.mark.parametrize("resamples", [0, 1])
def test_intervals_need_resampling_and_events(resamples: int) -> None:
    from laneintent.live.events import EpisodeMatches

    none = np.zeros(0, dtype=bool)
    empty = lead_time_summary(_outcomes([], [], [], []), 0, EpisodeMatches(none, none), 1.0,
                              (1.0,), bootstrap_resamples=resamples, bootstrap_level=0.9,
                              seed=0)
    assert empty["bootstrap"] == {} and empty["lane_changes_scored"] == 0
    some = lead_time_summary(_outcomes([1.0], [4.0], [1.0], [0]), 1,
                             EpisodeMatches(np.array([True]), np.array([True])), 1.0, (1.0,),
                             bootstrap_resamples=resamples, bootstrap_level=0.9, seed=0)
    assert bool(some["bootstrap"]) == (resamples > 0)


def test_the_false_alarm_interval_by_hand() -> None:
    from laneintent.evaluation.metrics import bootstrap_interval
    from laneintent.live.events import EpisodeMatches, Episodes, false_alarm_interval

    # Six vehicles scored 700, 300, 1000, 500, 800 and 200 windows (0.1 s each) with 2, 1, 0,
    # 3, 1 and 4 false alarms; vehicle 1 has one matched episode more, vehicle 2 one
    # unresolved: neither counts.
    counts, alarms = np.array([700, 300, 1000, 500, 800, 200]), np.array([2, 1, 0, 3, 1, 4])
    window_vehicle = np.repeat(np.arange(6), counts)
    vehicle = np.r_[np.repeat(np.arange(6), alarms), 1, 2]
    n = len(vehicle)
    episodes = Episodes(vehicle, np.full(n, LCL), np.arange(n), np.arange(n))
    matches = EpisodeMatches(np.r_[np.zeros(n - 2, dtype=bool), True, False],
                             np.r_[np.ones(n - 1, dtype=bool), False])
    got = false_alarm_interval(episodes, matches, window_vehicle, bootstrap_resamples=200,
                               bootstrap_level=0.9, seed=5)
    hours = counts * 0.1 / 3600

    def interval(**options: object) -> dict:
        rate = bootstrap_interval(lambda w: float(np.sum(w * alarms) / np.sum(w * hours)),
                                  np.arange(6), **options)
        return {"low": round(rate["low"], 3), "high": round(rate["high"], 3)}

    assert got == interval(n_resamples=200, level=0.9, seed=12)
    # Sensitive to each of them: another seed, count or level gives another interval.
    for other in ({"n_resamples": 200, "level": 0.9, "seed": 5},
                  {"n_resamples": 1000, "level": 0.9, "seed": 12},
                  {"n_resamples": 200, "level": 0.95, "seed": 12}):
        assert got != interval(**other), other
    rate = bootstrap_interval(lambda w: float(np.sum(w * alarms) / np.sum(w * hours)),
                              np.arange(6), n_resamples=200, level=0.9, seed=12)
    assert got == {"low": round(rate["low"], 3), "high": round(rate["high"], 3)}
    # Codes read as floats (a CSV) are the same vehicles.
    assert false_alarm_interval(episodes, matches, window_vehicle.astype(float),
                                bootstrap_resamples=200, bootstrap_level=0.9, seed=5) == got
    assert got["low"] != round(rate["low"], 4) or got["high"] != round(rate["high"], 4)
    assert 0 <= got["low"] < 11 / (350 / 3600) < got["high"]
    # One vehicle: an interval; none: no interval.
    one = false_alarm_interval(Episodes(*(np.zeros(1, dtype=np.int64),) * 4),
                               EpisodeMatches(np.array([False]), np.array([True])),
                               np.zeros(50, dtype=np.int64), bootstrap_resamples=20,
                               bootstrap_level=0.9, seed=0)
    assert one == {"low": 720.0, "high": 720.0}  # 1 alarm in 5 s
    nothing = np.zeros(0, dtype=np.int64)
    assert false_alarm_interval(Episodes(nothing, nothing, nothing, nothing),
                                EpisodeMatches(nothing.astype(bool), nothing.astype(bool)),
                                nothing, bootstrap_resamples=20, bootstrap_level=0.9,
                                seed=0) == {"low": None, "high": None}


def test_vehicle_codes_beyond_the_frame_span_stay_apart() -> None:
    # Vehicle 0 scored at frames 20-31 announcing LCL; vehicle 38 changes lanes at frame 30 and
    # was never scored. 38 is the key span here (last frame 31 + horizon 5 + 2): keys that
    # mixed vehicles with frames would find vehicle 0's steps for vehicle 38.
    from laneintent.live.events import Crossings

    crossings = Crossings(np.array([38]), np.array([30]), np.array([LCL], dtype=np.int8),
                          np.array([np.iinfo(np.int64).min // 2]))
    frames = np.arange(20, 32)
    outcomes = crossing_outcomes(crossings, np.zeros(len(frames), dtype=np.int64), frames,
                                 np.full(len(frames), LCL, dtype=np.int8), 5)
    assert len(outcomes) == 0


def test_the_median_lead_interval_is_seeded_and_sized_as_asked() -> None:
    from laneintent.evaluation.events import weighted_median
    from laneintent.evaluation.metrics import bootstrap_interval
    from laneintent.live.events import EpisodeMatches

    leads = [0.3, 0.8, 1.1, 1.6, 2.0, 2.4, 2.9, 3.3, 3.8, 4.0]
    outcomes = _outcomes(leads, [4.0] * 10, leads, list(range(10)))
    matches = EpisodeMatches(np.ones(10, dtype=bool), np.ones(10, dtype=bool))
    got = lead_time_summary(outcomes, 10, matches, 1.0, (1.0,), bootstrap_resamples=30,
                            bootstrap_level=0.6, seed=9)["bootstrap"]["median_lead_s"]

    def interval(**options: object) -> dict:
        values = bootstrap_interval(lambda w: weighted_median(outcomes.first_flag_s, w),
                                    outcomes.vehicle, **options)
        return {"low": round(values["low"], 4), "high": round(values["high"], 4)}

    assert got == interval(n_resamples=30, level=0.6, seed=9)
    # The test can tell a wrong seed, count or level apart.
    assert got != interval(n_resamples=30, level=0.6, seed=0)
    assert got != interval(n_resamples=1000, level=0.95, seed=9)


def test_episodes_match_a_crossing_up_to_the_step_before_it() -> None:
    from laneintent.live.events import Crossings, Episodes

    # A crossing at frame 100, horizon 40: announcements touching frames 60-99 count.
    crossings = Crossings(np.array([1]), np.array([100]), np.array([LCL], dtype=np.int8),
                          np.array([np.iinfo(np.int64).min // 2]))
    episodes = Episodes(np.array([1, 1, 1, 1]), np.full(4, LCL, dtype=np.int8),
                        np.array([99, 100, 50, 40]), np.array([105, 110, 60, 59]))
    matches = match_episodes(episodes, crossings, np.array([0, 140]), HORIZON)
    assert matches.matched.tolist() == [True, False, True, False]
    # Frame 140 is exactly 40 frames after the second one began: its outcome is known.
    assert matches.resolved.tolist() == [True, True, True, True]
    assert not match_episodes(episodes, crossings, np.array([0, 139]), HORIZON).resolved[1]


def test_each_vehicle_keeps_its_own_previous_crossing() -> None:
    # Vehicle 1: lane 2 -> 3 at frame 100. Vehicle 2: 3 -> 2 at 200, -> 3 at 250, -> 2 at 300.
    f1, f2 = np.arange(50, 151), np.arange(150, 351)
    lane2 = np.where(f2 < 200, 3, np.where(f2 < 250, 2, np.where(f2 < 300, 3, 2)))
    vehicle = np.r_[np.full(len(f1), 1), np.full(len(f2), 2)]
    frame = np.r_[f1, f2]
    lane = np.r_[np.where(f1 < 100, 2, 3), lane2]
    crossings = find_crossings(vehicle, frame, lane, frozenset(), 5)
    assert crossings.vehicle.tolist() == [1, 2, 2, 2]
    assert crossings.frame.tolist() == [100, 200, 250, 300]
    sentinel = np.iinfo(np.int64).min // 2
    assert crossings.previous_frame.tolist() == [sentinel, sentinel, 200, 250]
    assert crossings.previous_frame.dtype == np.int64 and crossings.side.dtype == np.int8


def test_the_dwell_is_the_one_asked_for() -> None:
    # The 2-frame flicker of vehicle 1 into lane 1 is a pair of crossings once 2 frames settle.
    strict = find_crossings(*_lanes(), interim_lanes=frozenset({7, 8}), min_dwell_frames=5)
    loose = find_crossings(*_lanes(), interim_lanes=frozenset({7, 8}), min_dwell_frames=2)
    assert len(loose) == len(strict) + 2
    assert 120 in loose.frame.tolist() and 120 not in strict.frame.tolist()


def test_histogram_bin_starts_keep_six_places() -> None:
    from laneintent.live.events import lead_histogram

    outcomes = _outcomes([0.2, 0.0], [4.0, 4.0], [0.2, 0.0], [0, 1])
    rows = lead_histogram(outcomes, bin_s=0.1234567, horizon_s=0.5)
    assert [row["lead_s"] for row in rows] == [0.0, 0.123457, 0.246913, 0.37037, 0.493827]
    assert [row["crossings"] for row in rows] == [0, 1, 0, 0, 0]


def _crossing(vehicle: list[int], frame: list[int], side: list[int]):
    from laneintent.live.events import Crossings

    vehicle_a, frame_a = np.asarray(vehicle, dtype=np.int64), np.asarray(frame, dtype=np.int64)
    previous = np.full(len(vehicle_a), np.iinfo(np.int64).min // 2)
    previous[1:] = np.where(vehicle_a[1:] == vehicle_a[:-1], frame_a[:-1], previous[1:])
    return Crossings(vehicle_a, frame_a, np.asarray(side, dtype=np.int8), previous)


def test_outcomes_at_the_edges_of_the_scored_steps() -> None:
    one = _crossing([0], [100], [LCL])
    # The step just before the crossing is looked at, and it can be the last scored step.
    frames = np.arange(90, 100)
    state = np.where(frames == 99, LCL, LK).astype(np.int8)
    outcomes = crossing_outcomes(one, np.zeros(10, dtype=np.int64), frames, state, HORIZON)
    assert outcomes.first_flag_s.tolist() == pytest.approx([0.1])
    assert outcomes.observed_s.tolist() == pytest.approx([1.0])
    # A single scored step.
    single = crossing_outcomes(one, np.array([0]), np.array([97]),
                               np.array([LCL], dtype=np.int8), HORIZON)
    assert single.first_flag_s.tolist() == pytest.approx([0.3])
    # No scored step at all, and no crossing at all: no outcome, no error.
    empty = np.zeros(0, dtype=np.int64)
    assert len(crossing_outcomes(one, empty, empty, empty.astype(np.int8), HORIZON)) == 0
    assert len(crossing_outcomes(_crossing([], [], []), np.array([0]), np.array([5]),
                                 np.array([LCL], dtype=np.int8), HORIZON)) == 0


def test_a_second_crossing_looks_back_to_the_first_one_inclusive() -> None:
    # Vehicle 0 changes left at 100 and right at 120, scored 90-119, announcing LCR at 95-99
    # (before the first crossing: not the second one's) and at 100-103 (its first frame on).
    two = _crossing([0, 0], [100, 120], [LCL, LCR])
    frames = np.arange(90, 120)
    state = np.where((frames >= 95) & (frames <= 103), LCR, LK).astype(np.int8)
    outcomes = crossing_outcomes(two, np.zeros(len(frames), dtype=np.int64), frames, state,
                                 HORIZON)
    second = outcomes.event == 1
    # Observed from frame 100 (the first crossing's frame) on: 20 steps, 2.0 s.
    assert outcomes.observed_s[second].tolist() == pytest.approx([2.0])
    assert outcomes.first_flag_s[second].tolist() == pytest.approx([2.0])


def test_a_crossing_at_frame_0_finds_no_step_of_another_vehicle() -> None:
    # Vehicle 1 crosses at frame 0 (its horizon lies before the recording); vehicle 0 is
    # scored at frames 0-10 and announces LCL at 8. No key of vehicle 1's look-back may fall
    # on vehicle 0's steps.
    frames = np.arange(0, 11)
    state = np.where(frames == 8, LCL, LK).astype(np.int8)
    outcomes = crossing_outcomes(_crossing([1], [0], [LCL]), np.zeros(11, dtype=np.int64),
                                 frames, state, HORIZON)
    assert len(outcomes) == 0


def test_ids_and_frames_read_as_floats_give_integer_crossings_and_episodes() -> None:
    # A user's CSV gives float columns: the same crossings and episodes, as int64 (episode
    # vehicles index the tracked-frames array), sides as int8 whatever the states' dtype.
    vehicle, frame, lane = _lanes()
    crossings = find_crossings(vehicle.astype(float), frame.astype(float), lane, frozenset(), 5)
    expected = find_crossings(vehicle, frame, lane, frozenset(), 5)
    for name in ("vehicle", "frame", "previous_frame"):
        np.testing.assert_array_equal(getattr(crossings, name), getattr(expected, name))
        assert getattr(crossings, name).dtype == np.int64, name
    s_vehicle, s_frame, s_state = _scored()
    episodes = find_episodes(s_vehicle.astype(float), s_frame.astype(float),
                             s_state.astype(np.int64))
    reference = find_episodes(s_vehicle, s_frame, s_state)
    for name in ("vehicle", "side", "first", "last"):
        np.testing.assert_array_equal(getattr(episodes, name), getattr(reference, name))
    assert episodes.vehicle.dtype == episodes.first.dtype == episodes.last.dtype == np.int64
    assert episodes.side.dtype == np.int8
