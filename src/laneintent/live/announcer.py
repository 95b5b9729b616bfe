"""Announcements: a side whose probability stays at or above a threshold for k consecutive steps.

Per vehicle and side (left, right) a counter of consecutive scored steps with ``p >= threshold``;
a step without a window for the vehicle (history not yet full, or it left) resets it. The
vehicle's *state* at a step is the side whose counter reached ``k`` (the more probable one if
both do, possible only for thresholds <= 0.5), else lane keeping; an *announcement* is a step
whose state is a side that differs from the state of the vehicle's previous scored step.
"""

from __future__ import annotations

import numpy as np

from laneintent.data.labels import LCL, LCR, LK
from laneintent.live.slots import Slots


class Announcer:
    """Stateful announcer over frames (module docstring)."""

    def __init__(self, threshold: float, consecutive_steps: int) -> None:
        self.threshold = threshold
        self.k = consecutive_steps
        self._count = np.zeros((0, 2), dtype=np.int64)
        self._last_frame = np.zeros(0, dtype=np.int64)
        self._state = np.zeros(0, dtype=np.int8)
        self._slots = Slots()

    def _grow(self, size: int) -> None:
        old = len(self._last_frame)
        if size <= old:
            return
        new = max(size, 2 * old, 64)
        self._count = np.concatenate([self._count, np.zeros((new - old, 2), dtype=np.int64)])
        self._last_frame = np.concatenate([self._last_frame,
                                           np.full(new - old, np.iinfo(np.int64).min // 2)])
        self._state = np.concatenate([self._state, np.full(new - old, LK, dtype=np.int8)])

    def update(self, frame: int, vehicle: np.ndarray,
               proba: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """States ``(n,)`` (LCL / LK / LCR codes) and announcement flags ``(n,)`` at ``frame``.

        ``vehicle`` ``(n,)`` distinct ids scored at this frame, ``proba`` ``(n, 3)`` their
        (LCL, LK, LCR) probabilities. Frames must increase from call to call.
        """
        if len(vehicle) == 0:
            return np.zeros(0, dtype=np.int8), np.zeros(0, dtype=bool)
        vehicle = self._slots(np.asarray(vehicle, dtype=np.int64))
        self._grow(len(self._slots))
        proba = np.asarray(proba, dtype=float)
        sides = proba[:, [LCL, LCR]]
        above = sides >= self.threshold
        continued = (self._last_frame[vehicle] == frame - 1)[:, None]
        count = np.where(above, np.where(continued, self._count[vehicle] + 1, 1), 0)
        reached = count >= self.k
        state = np.full(len(vehicle), LK, dtype=np.int8)
        left_wins = reached[:, 0] & (~reached[:, 1] | (sides[:, 0] >= sides[:, 1]))
        state[reached[:, 1]] = LCR
        state[left_wins] = LCL
        previous = np.where(continued[:, 0], self._state[vehicle], LK)
        announced = (state != LK) & (state != previous)
        self._count[vehicle] = count
        self._last_frame[vehicle] = frame
        self._state[vehicle] = state
        return state, announced
