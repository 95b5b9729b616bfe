"""A known highD scene for the reader's tests: two carriageways of three lanes, four lane
changes with cosine lateral profiles, lane keepers, a truck; the truth as functions of time."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from laneintent.data.lanechanges import LEFT, RIGHT
from laneintent.data.sources.highd.writer import SceneVehicle, write_highd

RATE = 25.0
ROAD_LENGTH = 400.0
UPPER = (8.0, 11.75, 15.5, 19.25)
LOWER = (21.5, 25.25, 29.0, 32.75)
LANE_WIDTH = 3.75
CHANGE_S = 4.0
"""Duration of a lane change (the cosine's half period); the border is crossed halfway."""


def lane_centre(lane: int) -> float:
    return (lane - 0.5) * LANE_WIDTH


@dataclass(frozen=True)
class Truth:
    """One vehicle: constant speed, at most one lane change crossing the border at ``cross_s``."""

    vehicle_id: int
    direction: int
    first_frame: int
    y0: float
    speed: float
    from_lane: int
    to_lane: int
    cross_s: float = np.inf
    length: float = 4.5
    width: float = 1.8
    vehicle_class: str = "Car"
    frames: int = 350

    def local_y(self, t: np.ndarray) -> np.ndarray:
        return self.y0 + self.speed * (t - self.first_frame / RATE)

    def local_x(self, t: np.ndarray) -> np.ndarray:
        c0, c1 = lane_centre(self.from_lane), lane_centre(self.to_lane)
        phase = np.clip((t - (self.cross_s - CHANGE_S / 2)) / CHANGE_S, 0.0, 1.0)
        return c0 + (c1 - c0) * (1 - np.cos(np.pi * phase)) / 2

    def vehicle(self) -> SceneVehicle:
        frames = np.arange(self.first_frame, self.first_frame + self.frames)
        t = frames / RATE
        return SceneVehicle(self.vehicle_id, self.direction, frames, self.local_y(t),
                            self.local_x(t), self.length, self.width, self.vehicle_class)


SCENE = (
    # lower carriageway (drivingDirection 2)
    Truth(1, 2, 3, 20.0, 20.0, 2, 1, cross_s=9.01),
    Truth(2, 2, 0, 60.0, 20.0, 2, 2),
    Truth(3, 2, 10, 30.0, 18.0, 1, 2, cross_s=10.33, length=12.0, width=2.5,
          vehicle_class="Truck"),
    # upper carriageway (drivingDirection 1); vehicle 4's rear is at the road's start at first
    Truth(4, 1, 0, 4.5, 22.0, 1, 2, cross_s=8.77),
    Truth(5, 1, 7, 50.0, 21.0, 3, 2, cross_s=11.05),
    Truth(6, 1, 0, 90.0, 22.0, 2, 2),
)

EXPECTED_CHANGES = {
    # Hand computed: the 25 Hz laneId changes at the first frame j >= 25 * cross_s
    # (9.01 s -> 226, 10.33 -> 259, 8.77 -> 220, 11.05 -> 277); the 10 Hz lane is that of the
    # last highD frame at or before k / 10 s, so the change is at k = ceil(j / 2.5).
    "01_lower": [(1, 91, 2, 1, LEFT), (3, 104, 1, 2, RIGHT)],
    "01_upper": [(4, 88, 1, 2, RIGHT), (5, 111, 3, 2, LEFT)],
}


def write_scene(directory: Path, recording_id: int = 1,
                scene: tuple[Truth, ...] = SCENE) -> dict[str, Path]:
    return write_highd(directory, recording_id, [truth.vehicle() for truth in scene],
                       upper_markings=UPPER, lower_markings=LOWER, road_length=ROAD_LENGTH,
                       frame_rate=RATE)
