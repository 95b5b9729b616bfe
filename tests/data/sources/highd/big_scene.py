"""A highD scene large enough to train on, for the pipeline test (tests/test_pipeline_highd.py).

Per recording, both carriageways of three lanes (the markings of :mod:`.scene`) over a
:data:`ROAD_LENGTH` m section at 25 Hz. Vehicles enter at the section's start (rear at
``local_y`` 0) with lane-dependent speeds (left lane fastest, trucks on the right lane) and
drive until their front reaches the section's end: 15-25 s each. About a fifth change lane once,
left or right, on a cosine lateral profile of 3-6 s crossing the border halfway, with their
speed blending to the target lane's; lane keepers wander a little laterally. A candidate that
would come closer than a plausible gap to a vehicle it shares a lane with (bodies overlapping
laterally) at any frame is left out, so the scene has no collisions and tailgating.

The truth a test compares with is the plan of the kept vehicles: :attr:`BigScene.changes`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from laneintent.data.sources.highd.convert import recording_name
from laneintent.data.sources.highd.writer import SceneVehicle, scene_lanes, write_highd
from tests.data.sources.highd.scene import LANE_WIDTH, LOWER, RATE, UPPER, lane_centre

ROAD_LENGTH = 420.0
"""Section length (m), about highD's."""

LANES = 3
BORDERS = tuple(k * LANE_WIDTH for k in range(LANES + 1))
"""Canonical lane borders (m from the left road edge) of both carriageways."""

LANE_SPEED_M_S = {1: 26.0, 2: 23.0, 3: 20.5}
"""Mean speed per canonical lane (1 = leftmost, next to the median): dense highD traffic."""

ENTRY_WINDOW_S = 60.0
"""Vehicles enter during the first this many seconds of a recording."""

MEAN_TIME_GAP_S = 3.0
"""Mean time between entries in one lane (1.2 s at least): ~1200 vehicles/h per lane."""

CHANGE_SHARE = 0.22
"""Share of candidates planned to change lane (fewer are kept: cut-ins are rejected more)."""

TRUCK_SHARE = 0.15
"""Share of right-lane (lane 3) candidates that are trucks."""

FIRST_CROSSING_S = 8.5
"""Earliest border crossing after entry: 4 s of history before a window at TTLC 4 s."""

MIN_AFTER_CROSSING_S = 3.5
"""Time at least left in the section after the crossing (the new lane is settled)."""


def min_gap_m(speed: np.ndarray) -> np.ndarray:
    """The closest plausible bumper-to-bumper distance at ``speed`` (m/s): 0.6 s, 5 m at least."""
    return np.maximum(5.0, 0.6 * speed)


@dataclass(frozen=True)
class PlannedVehicle:
    """One vehicle of the plan: its track and the lane change it makes (``change`` -1 left,
    +1 right, 0 none; canonical lanes ``from_lane`` -> ``from_lane + change``)."""

    vehicle: SceneVehicle
    speed: np.ndarray
    from_lane: int
    change: int


@dataclass(frozen=True)
class BigScene:
    """The kept vehicles of one recording and, per canonical recording (``01_upper``, ...),
    the planned lane changes ``{"left": n, "right": n, "vehicles": n}``."""

    recording_id: int
    vehicles: tuple[PlannedVehicle, ...]

    @property
    def changes(self) -> dict[str, dict[str, int]]:
        out = {}
        for direction in (1, 2):
            mine = [p for p in self.vehicles if p.vehicle.direction == direction]
            out[recording_name(self.recording_id, direction)] = {
                "left": sum(p.change < 0 for p in mine),
                "right": sum(p.change > 0 for p in mine),
                "vehicles": len(mine),
            }
        return out


def _candidate(rng: np.random.Generator, vehicle_id: int, direction: int, lane: int,
               entry_frame: int) -> PlannedVehicle:
    truck = lane == LANES and rng.random() < TRUCK_SHARE
    length = float(np.round(rng.uniform(12.0, 16.0) if truck else rng.uniform(4.0, 5.0), 1))
    width = 2.5 if truck else float(np.round(rng.uniform(1.75, 2.0), 2))
    change = 0
    if rng.random() < CHANGE_SHARE:
        moves = [m for m in (-1, 1) if 1 <= lane + m <= LANES]
        change = int(rng.choice(moves))
    own = rng.normal(0.0, 0.6)
    v_from = (21.0 if truck else LANE_SPEED_M_S[lane]) + own
    v_to = (21.5 if truck else LANE_SPEED_M_S[lane + change]) + own
    # The crossing is planned against the shortest possible stay, so that it always happens
    # at least MIN_AFTER_CROSSING_S before the front leaves the section.
    shortest_s = (ROAD_LENGTH - length) / (max(v_from, v_to) + 0.5)
    cross_s = rng.uniform(FIRST_CROSSING_S, shortest_s - MIN_AFTER_CROSSING_S)
    change_s = rng.uniform(3.0, 6.0)
    t = np.arange(int(40.0 * RATE)) / RATE
    phase = np.clip((t - (cross_s - change_s / 2)) / change_s, 0.0, 1.0)
    blend = (1.0 - np.cos(np.pi * phase)) / 2.0
    speed = (v_from + (v_to - v_from) * blend
             + 0.4 * np.sin(2 * np.pi * t / rng.uniform(10.0, 25.0) + rng.uniform(0, 2 * np.pi)))
    front = length + np.r_[0.0, np.cumsum(0.5 * (speed[1:] + speed[:-1]) / RATE)]
    inside = front <= ROAD_LENGTH
    n = int(np.argmin(inside)) if not inside.all() else len(front)
    c0, c1 = lane_centre(lane), lane_centre(lane + change)
    wander = rng.uniform(0.05, 0.25) * np.sin(2 * np.pi * t / rng.uniform(8.0, 20.0)
                                              + rng.uniform(0, 2 * np.pi))
    lateral = c0 + (c1 - c0) * blend + wander
    frames = entry_frame + np.arange(n)
    vehicle = SceneVehicle(vehicle_id, direction, frames, front[:n], lateral[:n], length, width,
                           "Truck" if truck else "Car")
    return PlannedVehicle(vehicle, speed[:n], lane, change)


def _conflicts(candidate: PlannedVehicle, kept: list[PlannedVehicle]) -> bool:
    """Whether ``candidate`` comes too close to a kept vehicle of its carriageway at any frame
    where their bodies overlap laterally."""
    c = candidate.vehicle
    for other in kept:
        o = other.vehicle
        if o.direction != c.direction:
            continue
        first, last = max(c.frames[0], o.frames[0]), min(c.frames[-1], o.frames[-1])
        if first > last:
            continue
        ci = slice(first - c.frames[0], last - c.frames[0] + 1)
        oi = slice(first - o.frames[0], last - o.frames[0] + 1)
        beside = np.abs(c.local_x[ci] - o.local_x[oi]) < 0.5 * (c.width + o.width) + 0.3
        c_ahead = c.local_y[ci] >= o.local_y[oi]
        gap = np.where(c_ahead, c.local_y[ci] - c.length - o.local_y[oi],
                       o.local_y[oi] - o.length - c.local_y[ci])
        follower_speed = np.where(c_ahead, other.speed[oi], candidate.speed[ci])
        if np.any(beside & (gap < min_gap_m(follower_speed))):
            return True
    return False


def build_scene(recording_id: int, seed: int = 0) -> BigScene:
    """The kept vehicles of recording ``recording_id`` (deterministic in ``recording_id`` and
    ``seed``); ids 1, 2, ... in order of planning, both carriageways."""
    rng = np.random.default_rng([seed, recording_id])
    entries = []
    for direction in (1, 2):
        for lane in range(1, LANES + 1):
            t = rng.uniform(0.0, MEAN_TIME_GAP_S)
            while t < ENTRY_WINDOW_S:
                entries.append((int(round(t * RATE)), direction, lane))
                t += 1.2 + rng.exponential(MEAN_TIME_GAP_S - 1.2)
    entries.sort()
    kept: list[PlannedVehicle] = []
    for entry_frame, direction, lane in entries:
        candidate = _candidate(rng, len(kept) + 1, direction, lane, entry_frame)
        if not _conflicts(candidate, kept):
            kept.append(candidate)
    for planned in kept:
        v = planned.vehicle
        lanes = scene_lanes(v.local_x, BORDERS, v.vehicle_id)
        # One clean change (or none), as planned: the truth the test compares with.
        assert np.count_nonzero(np.diff(lanes)) == abs(planned.change), v.vehicle_id
        assert lanes[0] == planned.from_lane and lanes[-1] == planned.from_lane + planned.change
    return BigScene(recording_id, tuple(kept))


def write_big_scene(directory: Path, recording_ids: tuple[int, ...] = (1, 2),
                    seed: int = 0) -> dict[str, dict[str, int]]:
    """Write the recordings into ``directory``; the planned changes per canonical recording."""
    changes: dict[str, dict[str, int]] = {}
    for recording_id in recording_ids:
        scene = build_scene(recording_id, seed)
        write_highd(directory, recording_id, [p.vehicle for p in scene.vehicles],
                    upper_markings=UPPER, lower_markings=LOWER, road_length=ROAD_LENGTH,
                    frame_rate=RATE)
        changes.update(scene.changes)
    return changes
