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
