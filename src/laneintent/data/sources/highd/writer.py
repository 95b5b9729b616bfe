"""Write a simulated scene as a highD recording: the inverse of the reader, for tests and fixtures.

A scene is a list of :class:`SceneVehicle` in canonical coordinates (the conventions of
:mod:`laneintent.data.sources.highd`): per highD frame the front position along the driving
direction (``local_y``) and the lateral centre from the left road edge of the vehicle's
carriageway (``local_x``). :func:`write_highd` writes ``XX_tracks.csv``, ``XX_tracksMeta.csv`` and
``XX_recordingMeta.csv`` with highD's exact column names and conventions: bounding-box upper-left
corner in the image frame (y downwards), the upper carriageway (``drivingDirection`` 1) driving
towards -x, highD's ``laneId`` numbering read off the lane markings, and ``precedingId`` /
``followingId`` (0 = none) as the nearest vehicle ahead / behind in the same lane and frame.

The reader mirrors the upper carriageway about the largest ``x + width`` of the file, so a scene
round-trips exactly when that equals ``road_length``: some vehicle's front (lower carriageway)
or rear (upper carriageway, ``local_y - length = 0``) must touch the road's end / start.
:func:`write_highd` refuses a scene that does not (``ValueError``).

Columns the reader does not use are filled plausibly: ``yVelocity``, ``x/yAcceleration`` by
differences, ``dhw`` (front-to-rear gap), ``thw``, ``ttc`` (0 = none), ``precedingXVelocity``,
sight distances to the road's ends; the left/right neighbour ids are 0.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from laneintent.data.sources.highd.convert import CLASSES, highd_lane_ids
from laneintent.data.sources.highd.files import (
    RECORDING_META_COLUMNS,
    TRACKS_COLUMNS,
    TRACKS_META_COLUMNS,
    RecordingMeta,
)


@dataclass(frozen=True)
class SceneVehicle:
    """One vehicle of a scene; arrays of shape ``(T,)`` over consecutive highD ``frames``.

    ``local_y``: front bumper along the driving direction (m); ``local_x``: lateral centre from
    the left road edge of its carriageway (m); ``direction``: highD ``drivingDirection``
    (1 upper, towards -x; 2 lower, towards +x); ``length`` / ``width`` in m.
    """

    vehicle_id: int
    direction: int
    frames: np.ndarray
    local_y: np.ndarray
    local_x: np.ndarray
    length: float = 4.5
    width: float = 1.8
    vehicle_class: str = "Car"

    def __post_init__(self) -> None:
        if self.direction not in (1, 2):
            raise ValueError(f"vehicle {self.vehicle_id}: direction must be 1 or 2")
        if self.vehicle_class not in CLASSES:
            raise ValueError(f"vehicle {self.vehicle_id}: class must be one of {list(CLASSES)}")
        shapes = {np.shape(self.frames), np.shape(self.local_y), np.shape(self.local_x)}
        if len(shapes) != 1 or np.ndim(self.frames) != 1 or len(self.frames) < 2:
            raise ValueError(f"vehicle {self.vehicle_id}: frames, local_y, local_x must be "
                             "1-d arrays of one length (at least 2)")
        if np.any(np.diff(self.frames) != 1):
            raise ValueError(f"vehicle {self.vehicle_id}: frames must be consecutive")


@dataclass(frozen=True)
class RecordingInfo:
    """The recordingMeta values a scene does not decide (highD's meanings)."""

    location_id: int = 1
    speed_limit: float = -1.0
    month: int = 9
    week_day: str = "Tue"
    start_time: str = "08:00"


def _markings_text(values: Sequence[float]) -> str:
    return ";".join(f"{v:g}" for v in values)


def scene_lanes(local_x: np.ndarray, borders: Sequence[float], vehicle_id: int) -> np.ndarray:
    """Canonical lane (1 = leftmost) of each lateral centre: lane ``k`` spans
    ``[borders[k - 1], borders[k])``; a centre off the carriageway is a ValueError."""
    lane = np.searchsorted(np.asarray(borders), local_x, side="right")
    if np.any((lane < 1) | (lane >= len(borders))):
        raise ValueError(f"vehicle {vehicle_id}: lateral position off the carriageway "
                         f"(borders {list(borders)})")
    return lane


def write_highd(directory: str | Path, recording_id: int, vehicles: Sequence[SceneVehicle], *,
                upper_markings: Sequence[float], lower_markings: Sequence[float],
                road_length: float, frame_rate: float = 25.0, decimals: int | None = 2,
                info: RecordingInfo | None = None) -> dict[str, Path]:
    """Write ``vehicles`` as highD recording ``recording_id`` into ``directory``.

    Parameters
    ----------
    directory
        Created if missing.
    recording_id
        The ``XX`` of the file names (two digits) and the recordingMeta ``id``.
    vehicles
        The scene; ids unique, positive.
    upper_markings, lower_markings
        y (m, image frame, increasing) of the lane markings of the upper / lower carriageway.
    road_length
        x extent of the recorded road (m); see the module docstring.
    frame_rate
        ``frameRate`` (Hz); highD frame ``f`` is at ``f / frame_rate`` s.
    decimals
        Decimals of the written floats (highD writes 2); ``None`` for full precision.
    info
        recordingMeta values that the scene does not decide.

    Returns
    -------
    dict
        ``{"tracks": path, "tracksMeta": path, "recordingMeta": path}``.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    info = info or RecordingInfo()
    upper = tuple(float(v) for v in upper_markings)
    lower = tuple(float(v) for v in lower_markings)
    meta = RecordingMeta(recording_id, frame_rate, 0.0, info.location_id, upper, lower)
    ids = [v.vehicle_id for v in vehicles]
    if len(set(ids)) != len(ids) or min(ids, default=1) < 1:
        raise ValueError("vehicle ids must be unique and positive")

    parts = []
    for v in sorted(vehicles, key=lambda v: v.vehicle_id):
        parts.append(_vehicle_rows(v, meta, road_length, frame_rate))
    tracks = pd.concat(parts, ignore_index=True)
    _fill_neighbours(tracks, frame_rate)
    reach = float((tracks["x"] + tracks["width"]).max())
    tolerance = 1e-6 if decimals is None else 10.0 ** -decimals
    if abs(reach - road_length) > tolerance:
        raise ValueError(f"the scene reaches x + width = {reach:g} m, not road_length = "
                         f"{road_length:g} m: the reader mirrors the upper carriageway about "
                         "the largest x + width (see the module docstring)")
    tracks_meta = _tracks_meta(tracks, vehicles)
    duration = float(tracks["frame"].max()) / frame_rate
    recording = pd.DataFrame([{
        "id": recording_id, "frameRate": frame_rate, "locationId": info.location_id,
        "speedLimit": info.speed_limit, "month": info.month, "weekDay": info.week_day,
        "startTime": info.start_time, "duration": round(duration, 2),
        "totalDrivenDistance": float(tracks_meta["traveledDistance"].sum()),
        "totalDrivenTime": float(tracks_meta["numFrames"].sum()) / frame_rate,
        "numVehicles": len(tracks_meta),
        "numCars": int((tracks_meta["class"] == "Car").sum()),
        "numTrucks": int((tracks_meta["class"] == "Truck").sum()),
        "upperLaneMarkings": _markings_text(upper), "lowerLaneMarkings": _markings_text(lower),
    }])
    paths = {kind: directory / f"{recording_id:02d}_{kind}.csv"
             for kind in ("tracks", "tracksMeta", "recordingMeta")}
    float_format = None if decimals is None else f"%.{decimals}f"
    tracks[list(TRACKS_COLUMNS)].to_csv(paths["tracks"], index=False, float_format=float_format)
    tracks_meta[list(TRACKS_META_COLUMNS)].to_csv(paths["tracksMeta"], index=False,
                                                  float_format=float_format)
    recording[list(RECORDING_META_COLUMNS)].to_csv(paths["recordingMeta"], index=False)
    return paths


def _vehicle_rows(v: SceneVehicle, meta: RecordingMeta, road_length: float,
                  rate: float) -> pd.DataFrame:
    upper = v.direction == 1
    frames = np.asarray(v.frames, dtype=np.int64)
    local_y = np.asarray(v.local_y, dtype=float)
    local_x = np.asarray(v.local_x, dtype=float)
    if upper:
        borders = [meta.upper[-1] - y for y in reversed(meta.upper)]
        x = road_length - local_y
        centre_y = meta.upper[-1] - local_x
    else:
        borders = [y - meta.lower[0] for y in meta.lower]
        x = local_y - v.length
        centre_y = meta.lower[0] + local_x
    lane = highd_lane_ids(meta, v.direction)[scene_lanes(local_x, borders, v.vehicle_id) - 1]
    x_velocity = np.gradient(x) * rate
    y = centre_y - 0.5 * v.width
    y_velocity = np.gradient(y) * rate
    return pd.DataFrame({
        "frame": frames, "id": v.vehicle_id, "x": x, "y": y, "width": v.length,
        "height": v.width, "xVelocity": x_velocity, "yVelocity": y_velocity,
        "xAcceleration": np.gradient(x_velocity) * rate,
        "yAcceleration": np.gradient(y_velocity) * rate,
        "frontSightDistance": x if upper else road_length - x - v.length,
        "backSightDistance": road_length - x - v.length if upper else x,
        "laneId": lane, "drivingDirection": v.direction,
        "local_y": local_y,
    })


def _fill_neighbours(tracks: pd.DataFrame, rate: float) -> None:
    """precedingId / followingId and the headway columns, in place (0 = none)."""
    order = tracks.sort_values(["frame", "drivingDirection", "laneId", "local_y"]).index
    ranked = tracks.loc[order]
    group = (ranked["frame"].astype(np.int64) * 1000 + ranked["drivingDirection"] * 100
             + ranked["laneId"]).to_numpy()
    same_ahead = np.r_[group[1:] == group[:-1], False]
    same_behind = np.r_[False, group[1:] == group[:-1]]
    ids = ranked["id"].to_numpy()
    ahead = np.r_[ids[1:], 0]
    behind = np.r_[0, ids[:-1]]
    front = ranked["local_y"].to_numpy()
    length = ranked["width"].to_numpy()
    speed = np.abs(ranked["xVelocity"].to_numpy())
    ahead_rear = np.r_[front[1:] - length[1:], 0.0]
    ahead_speed = np.r_[speed[1:], 0.0]
    gap = np.where(same_ahead, ahead_rear - front, 0.0)
    closing = speed - ahead_speed
    with np.errstate(divide="ignore", invalid="ignore"):
        thw = np.where(same_ahead & (speed > 0), gap / speed, 0.0)
        ttc = np.where(same_ahead & (closing > 0), gap / closing, 0.0)
    sign = np.where(ranked["drivingDirection"].to_numpy() == 1, -1.0, 1.0)
    values = {
        "precedingId": np.where(same_ahead, ahead, 0),
        "followingId": np.where(same_behind, behind, 0),
        "dhw": gap, "thw": thw, "ttc": ttc,
        "precedingXVelocity": np.where(same_ahead, sign * ahead_speed, 0.0),
    }
    for name, column in values.items():
        tracks.loc[order, name] = column
    for name in ("leftPrecedingId", "leftAlongsideId", "leftFollowingId", "rightPrecedingId",
                 "rightAlongsideId", "rightFollowingId"):
        tracks[name] = 0
    for name in ("precedingId", "followingId"):
        tracks[name] = tracks[name].astype(np.int64)


def _tracks_meta(tracks: pd.DataFrame, vehicles: Sequence[SceneVehicle]) -> pd.DataFrame:
    by_id = {v.vehicle_id: v for v in vehicles}
    rows = []
    for vehicle_id, track in tracks.groupby("id", sort=True):
        v = by_id[int(vehicle_id)]
        speed = track["xVelocity"].to_numpy()
        lanes = track["laneId"].to_numpy()
        rows.append({
            "id": int(vehicle_id), "width": v.length, "height": v.width,
            "initialFrame": int(track["frame"].iat[0]), "finalFrame": int(track["frame"].iat[-1]),
            "numFrames": len(track), "class": v.vehicle_class, "drivingDirection": v.direction,
            "traveledDistance": float(abs(track["x"].iat[-1] - track["x"].iat[0])),
            "minXVelocity": float(np.abs(speed).min()), "maxXVelocity": float(np.abs(speed).max()),
            "meanXVelocity": float(np.abs(speed).mean()),
            "minDHW": -1.0, "minTHW": -1.0, "minTTC": -1.0,
            "numLaneChanges": int(np.sum(lanes[1:] != lanes[:-1])),
        })
    return pd.DataFrame(rows)
