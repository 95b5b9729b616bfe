"""Lane-change events from per-frame lane ids, with the lane-id flicker of tracking removed.

A lane change is the first frame of a new lane after the vehicle's lane id settles: lane-id runs
shorter than ``min_dwell_frames`` (tracking flicker, a brief touch of the border) are absorbed by
the lane before them (or, at the start of a track, after them) before changes are read off.
Changes from or to an interim lane (ramps) are not events (paper §III-A). Lane 1 is leftmost, so
a change to a smaller lane id is a left change.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LEFT = -1
RIGHT = 1


@dataclass(frozen=True)
class LaneChangeEvents:
    """One row per lane change; all arrays of shape ``(n_events,)``.

    ``row`` indexes the first row (in the input order) of the new lane; ``direction`` is
    :data:`LEFT` or :data:`RIGHT`.
    """

    row: np.ndarray
    vehicle_id: np.ndarray
    frame: np.ndarray
    from_lane: np.ndarray
    to_lane: np.ndarray
    direction: np.ndarray

    def __len__(self) -> int:
        return len(self.row)

    @property
    def n_left(self) -> int:
        return int(np.sum(self.direction == LEFT))

    @property
    def n_right(self) -> int:
        return int(np.sum(self.direction == RIGHT))


def settled_lanes(vehicle_id: np.ndarray, lane_id: np.ndarray, min_dwell_frames: int) -> np.ndarray:
    """Lane id per row with runs shorter than ``min_dwell_frames`` absorbed by a neighbour run.

    Rows must be sorted by (vehicle, frame) with consecutive frames; shape ``(N,)`` in and out.
    A vehicle whose every run is short keeps its lanes unchanged.
    """
    vehicle_id = np.asarray(vehicle_id)
    lane = np.asarray(lane_id).astype(np.int64)
    n = len(lane)
    if n == 0:
        return lane.copy()
    new_vehicle = np.empty(n, dtype=bool)
    new_vehicle[0] = True
    new_vehicle[1:] = vehicle_id[1:] != vehicle_id[:-1]
    run_start = new_vehicle.copy()
    run_start[1:] |= lane[1:] != lane[:-1]
    starts = np.flatnonzero(run_start)
    lengths = np.diff(np.append(starts, n))
    run_of_row = np.cumsum(run_start) - 1
    long_run = lengths >= min_dwell_frames
    # Vehicles with no long run keep all their runs.
    vehicle_of_run = np.cumsum(new_vehicle)[starts] - 1
    has_long = np.zeros(vehicle_of_run.max() + 1, dtype=bool)
    np.logical_or.at(has_long, vehicle_of_run, long_run)
    keep_run = long_run | ~has_long[vehicle_of_run]
    keep_row = keep_run[run_of_row]
    # Forward fill from the last kept row of the same vehicle, then back fill track starts
    # (every vehicle has a kept row, so the next kept row of a track start is its own).
    vehicle_first = np.maximum.accumulate(np.where(new_vehicle, np.arange(n), 0))
    filled = np.maximum.accumulate(np.where(keep_row, np.arange(n), -1))
    missing = filled < vehicle_first
    out = lane[np.maximum(filled, 0)]
    if missing.any():
        next_kept = np.minimum.accumulate(np.where(keep_row, np.arange(n), n)[::-1])[::-1]
        out[missing] = lane[next_kept[missing]]
    return out


def find_lane_changes(
    vehicle_id: np.ndarray,
    frame: np.ndarray,
    lane_id: np.ndarray,
    interim_lanes: frozenset[int] | set[int],
    min_dwell_frames: int = 5,
) -> LaneChangeEvents:
    """Lane-change events of all vehicles; inputs of shape ``(N,)`` sorted by (vehicle, frame).

    Parameters
    ----------
    vehicle_id, frame, lane_id
        Per-row columns of a trajectory table.
    interim_lanes
        Lanes whose entry or exit is not a lane change (ramps).
    min_dwell_frames
        Lane-id runs shorter than this are flicker (default 5 frames = 0.5 s at 10 Hz).
    """
    vehicle_id = np.asarray(vehicle_id)
    lane = settled_lanes(vehicle_id, lane_id, min_dwell_frames)
    return lane_changes_from_settled(vehicle_id, frame, lane, interim_lanes)


def lane_changes_from_settled(
    vehicle_id: np.ndarray,
    frame: np.ndarray,
    settled_lane: np.ndarray,
    interim_lanes: frozenset[int] | set[int],
) -> LaneChangeEvents:
    """:func:`find_lane_changes` for lanes already through :func:`settled_lanes`.

    For callers that need the settled lanes themselves too (window labelling), so the flicker
    filter runs once. Inputs of shape ``(N,)`` sorted by (vehicle, frame).
    """
    vehicle_id = np.asarray(vehicle_id)
    frame = np.asarray(frame)
    lane = np.asarray(settled_lane).astype(np.int64)
    same_vehicle = vehicle_id[1:] == vehicle_id[:-1]
    changed = same_vehicle & (lane[1:] != lane[:-1])
    interim = sorted(interim_lanes)
    not_interim = ~np.isin(lane[1:], interim) & ~np.isin(lane[:-1], interim)
    rows = np.flatnonzero(changed & not_interim) + 1
    from_lane = lane[rows - 1]
    to_lane = lane[rows]
    return LaneChangeEvents(
        row=rows,
        vehicle_id=vehicle_id[rows],
        frame=frame[rows],
        from_lane=from_lane,
        to_lane=to_lane,
        direction=np.where(to_lane < from_lane, LEFT, RIGHT).astype(np.int8),
    )
