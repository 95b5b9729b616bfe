"""Announcer: threshold on k consecutive scored steps, resets on a missing step."""

from __future__ import annotations

import numpy as np

from laneintent.data.labels import LCL, LCR, LK
from laneintent.live.announcer import Announcer


def _proba(p_left: float, p_right: float) -> np.ndarray:
    return np.array([[p_left, 1.0 - p_left - p_right, p_right]])


def test_a_side_is_announced_on_the_kth_consecutive_step_above_the_threshold() -> None:
    announcer = Announcer(threshold=0.6, consecutive_steps=3)
    p_left = [0.7, 0.7, 0.7, 0.7, 0.5, 0.7, 0.7, 0.7]
    states, flags = zip(*(announcer.update(f, np.array([1]), _proba(p, 0.1))
                          for f, p in enumerate(p_left, start=1)), strict=True)
    assert [int(s[0]) for s in states] == [LK, LK, LCL, LCL, LK, LK, LK, LCL]
    assert [bool(a[0]) for a in flags] == [False, False, True, False, False, False, False, True]


def test_a_missing_step_restarts_the_count() -> None:
    announcer = Announcer(threshold=0.6, consecutive_steps=3)
    states = []
    for frame in (1, 2, 4, 5, 6):  # no window at frame 3 (the vehicle was not scored)
        state, announced = announcer.update(frame, np.array([7]), _proba(0.05, 0.9))
        states.append((int(state[0]), bool(announced[0])))
    assert states == [(LK, False), (LK, False), (LK, False), (LK, False), (LCR, True)]


def test_vehicles_are_counted_separately_and_a_switch_of_side_is_a_new_announcement() -> None:
    announcer = Announcer(threshold=0.3, consecutive_steps=1)
    state, announced = announcer.update(1, np.array([2, 5]),
                                        np.array([[0.45, 0.1, 0.45], [0.35, 0.2, 0.45]]))
    # Both sides pass a threshold below 0.5: the more probable wins, the left one on a tie.
    assert state.tolist() == [LCL, LCR] and announced.tolist() == [True, True]
    state, announced = announcer.update(2, np.array([2, 5]),
                                        np.array([[0.1, 0.2, 0.7], [0.1, 0.2, 0.7]]))
    assert state.tolist() == [LCR, LCR] and announced.tolist() == [True, False]
    state, announced = announcer.update(3, np.array([5]), np.array([[0.1, 0.8, 0.1]]))
    assert state.tolist() == [LK] and announced.tolist() == [False]


def test_sparse_vehicle_ids_take_one_slot_each() -> None:
    announcer = Announcer(threshold=0.6, consecutive_steps=2)
    ids = np.array([5, 2**31 - 1])  # a replayed file may number vehicles sparsely
    announcer.update(1, ids, np.array([[0.7, 0.2, 0.1], [0.1, 0.2, 0.7]]))
    state, announced = announcer.update(2, ids, np.array([[0.7, 0.2, 0.1], [0.1, 0.2, 0.7]]))
    assert state.tolist() == [LCL, LCR] and announced.tolist() == [True, True]
    assert len(announcer._count) < 1000  # arrays grow with the vehicles, not the largest id
