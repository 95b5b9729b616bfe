import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from laneintent.data.lanechanges import (
    LEFT,
    RIGHT,
    find_lane_changes,
    lane_changes_from_settled,
    settled_lanes,
)


def test_flicker_shorter_than_dwell_is_absorbed_and_change_is_at_settled_frame() -> None:
    vehicle = np.array([1] * 12 + [2] * 6)
    lane = np.array([3, 3, 3, 3, 3, 4, 3, 4, 4, 4, 4, 4, 2, 2, 1, 2, 2, 2])
    settled = settled_lanes(vehicle, lane, 3)
    assert settled.tolist() == [3] * 7 + [4] * 5 + [2] * 6
    events = find_lane_changes(vehicle, np.arange(18) + 100, lane, {7}, 3)
    assert events.row.tolist() == [7]
    assert events.frame.tolist() == [107]
    assert events.direction.tolist() == [RIGHT]
    assert (events.n_left, events.n_right) == (0, 1)


def test_short_first_run_takes_the_following_lane() -> None:
    vehicle = np.array([1] * 12)
    lane = np.array([4, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3, 3])
    assert settled_lanes(vehicle, lane, 3).tolist() == [3] * 12


def test_short_first_run_of_several_frames_takes_the_following_lane() -> None:
    vehicle = np.array([1] * 6 + [2] * 5)
    lane = np.array([4, 4, 3, 3, 3, 3, 1, 1, 2, 2, 2])
    assert settled_lanes(vehicle, lane, 3).tolist() == [3] * 6 + [2] * 5


def test_interim_lanes_do_not_produce_events_and_left_is_smaller_id() -> None:
    vehicle = np.array([5] * 30)
    lane = np.array([7] * 10 + [6] * 10 + [5] * 10)
    events = find_lane_changes(vehicle, np.arange(30), lane, {7, 8}, 5)
    assert events.from_lane.tolist() == [6]
    assert events.to_lane.tolist() == [5]
    assert events.direction.tolist() == [LEFT]
    assert events.row.tolist() == [20]


def test_vehicle_boundaries_are_not_lane_changes() -> None:
    vehicle = np.array([1] * 10 + [2] * 10)
    lane = np.array([1] * 10 + [2] * 10)
    assert len(find_lane_changes(vehicle, np.arange(20), lane, set(), 5)) == 0


@given(st.lists(st.tuples(st.integers(1, 4), st.integers(1, 15)), min_size=1, max_size=8))
def test_without_filter_every_lane_transition_is_an_event(runs: list[tuple[int, int]]) -> None:
    lane = np.concatenate([np.full(n, lane_id) for lane_id, n in runs])
    vehicle = np.zeros(len(lane), dtype=int)
    events = find_lane_changes(vehicle, np.arange(len(lane)), lane, set(), 1)
    expected = int(np.sum(lane[1:] != lane[:-1]))
    assert len(events) == expected
    assert np.all(lane[events.row] != lane[events.row - 1])


@given(st.lists(st.tuples(st.integers(1, 4), st.integers(1, 15)), min_size=1, max_size=8),
       st.integers(2, 8))
def test_settled_lanes_come_from_long_runs_unless_the_track_has_none(
    runs: list[tuple[int, int]], dwell: int
) -> None:
    lane = np.concatenate([np.full(n, lane_id) for lane_id, n in runs])
    vehicle = np.zeros(len(lane), dtype=int)
    settled = settled_lanes(vehicle, lane, dwell)
    long_lanes = {lane_id for lane_id, n in _runs(lane) if n >= dwell}
    if long_lanes:
        assert set(np.unique(settled).tolist()) <= long_lanes
        # rows that were in a long run keep their lane
        in_long_run = np.repeat([n >= dwell for _, n in _runs(lane)],
                                [n for _, n in _runs(lane)])
        assert np.array_equal(settled[in_long_run], lane[in_long_run])
    else:
        assert settled.tolist() == lane.tolist()


def _runs(lane: np.ndarray) -> list[tuple[int, int]]:
    out: list[tuple[int, int]] = []
    for value in lane:
        if out and out[-1][0] == value:
            out[-1] = (value, out[-1][1] + 1)
        else:
            out.append((int(value), 1))
    return out


@pytest.mark.parametrize("dwell", [0, 1])
def test_dwell_of_one_or_less_changes_nothing(dwell: int) -> None:
    lane = np.array([1, 2, 1, 2])
    assert settled_lanes(np.zeros(4), lane, dwell).tolist() == [1, 2, 1, 2]


def test_empty_table_has_no_settled_lanes_and_no_events() -> None:
    empty = np.array([], dtype=np.int64)
    settled = settled_lanes(empty, empty, 5)
    assert settled.tolist() == []
    assert settled.dtype == np.int64
    assert len(find_lane_changes(empty, empty, empty, {7})) == 0


def test_dwell_of_two_absorbs_single_frame_flicker_only() -> None:
    vehicle = np.zeros(11, dtype=int)
    lane = np.array([2, 2, 2, 3, 2, 2, 2, 3, 3, 2, 2])
    assert settled_lanes(vehicle, lane, 2).tolist() == [2] * 7 + [3, 3, 2, 2]


def test_default_dwell_is_five_frames() -> None:
    vehicle = np.zeros(25, dtype=int)
    five = np.array([2] * 10 + [3] * 5 + [2] * 10)
    events = find_lane_changes(vehicle, np.arange(25), five, set())
    assert events.row.tolist() == [10, 15]
    assert events.direction.tolist() == [RIGHT, LEFT]
    four = np.array([2] * 10 + [3] * 4 + [2] * 11)
    assert len(find_lane_changes(vehicle, np.arange(25), four, set())) == 0


def test_track_start_in_the_previous_vehicle_last_lane_is_still_a_new_run() -> None:
    # Vehicle 2 starts with two frames of lane 2, the last lane of vehicle 1: a short run of
    # its own (taken over by the lane after it), not the tail of vehicle 1's long run.
    vehicle = np.array([1] * 5 + [2] * 7)
    lane = np.array([2] * 5 + [2, 2, 3, 3, 3, 3, 3])
    assert settled_lanes(vehicle, lane, 3).tolist() == [2] * 5 + [3] * 7


def test_short_track_starts_take_the_next_lane_of_their_own_vehicle() -> None:
    # Vehicle 1 has only short runs (kept as they are); vehicles 2 and 3 start with flicker,
    # which takes the first settled lane of the same vehicle, never one of a later vehicle.
    vehicle = np.array([1] * 3 + [2] * 7 + [3] * 8)
    lane = np.concatenate([[1, 2, 1], [5, 2, 2, 2, 3, 3, 3], [4, 4, 1, 1, 1, 2, 2, 2]])
    expected = np.concatenate([[1, 2, 1], [2, 2, 2, 2, 3, 3, 3], [1, 1, 1, 1, 1, 2, 2, 2]])
    assert settled_lanes(vehicle, lane, 3).tolist() == expected.tolist()


def test_lane_ids_stay_integers_whatever_the_input_dtype() -> None:
    vehicle = np.zeros(12, dtype=int)
    for lane in (np.array([3] * 6 + [2] * 6, dtype=np.int8), np.array([3.0] * 6 + [2.0] * 6)):
        settled = settled_lanes(vehicle, lane, 3)
        assert settled.dtype == np.int64
        events = find_lane_changes(vehicle, np.arange(12), lane, set(), 3)
        assert events.from_lane.dtype == events.to_lane.dtype == np.int64
        assert events.direction.dtype == np.int8
        assert (events.from_lane.tolist(), events.to_lane.tolist()) == ([3], [2])
        assert events.direction.tolist() == [LEFT]


def test_change_into_or_out_of_an_interim_lane_is_not_an_event() -> None:
    vehicle = np.zeros(40, dtype=int)
    lane = np.array([5] * 10 + [7] * 10 + [6] * 10 + [5] * 10)
    events = find_lane_changes(vehicle, np.arange(40), lane, frozenset({7}))
    assert events.row.tolist() == [30]
    assert (events.from_lane.tolist(), events.to_lane.tolist()) == ([6], [5])
    assert events.direction.tolist() == [LEFT]


def test_events_of_every_vehicle_carry_their_vehicle_frame_and_side() -> None:
    vehicle = np.array([10] * 10 + [20] * 10 + [30] * 15)
    frame = np.concatenate([np.arange(10) + 100, np.arange(10) + 500, np.arange(15) + 900])
    lane = np.array([1] * 10 + [2] * 5 + [3] * 5 + [4] * 5 + [3] * 5 + [2] * 5)
    events = find_lane_changes(vehicle, frame, lane, set(), 5)
    assert events.row.tolist() == [15, 25, 30]
    assert events.vehicle_id.tolist() == [20, 30, 30]
    assert events.frame.tolist() == [505, 905, 910]
    assert events.from_lane.tolist() == [2, 4, 3]
    assert events.to_lane.tolist() == [3, 3, 2]
    assert events.direction.tolist() == [RIGHT, LEFT, LEFT]
    assert (len(events), events.n_left, events.n_right) == (3, 2, 1)


def test_lane_changes_from_settled_reads_each_transition_even_of_one_frame_runs() -> None:
    vehicle = np.array([4] * 6)
    events = lane_changes_from_settled(vehicle, np.arange(6) + 50, np.array([1, 1, 2, 3, 3, 2]),
                                       set())
    assert events.row.tolist() == [2, 3, 5]
    assert events.frame.tolist() == [52, 53, 55]
    assert events.from_lane.tolist() == [1, 2, 3]
    assert events.to_lane.tolist() == [2, 3, 2]
    assert events.direction.tolist() == [RIGHT, RIGHT, LEFT]
    assert events.vehicle_id.tolist() == [4, 4, 4]
