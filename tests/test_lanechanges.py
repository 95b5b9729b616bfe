import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from laneintent.lanechanges import LEFT, RIGHT, find_lane_changes, settled_lanes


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
