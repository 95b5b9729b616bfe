"""Road geometry of the two NGSIM sites: lanes, their lateral borders and longitudinal extent.

Lane numbering is NGSIM's: 1 = leftmost mainline lane. US-101 has five mainline lanes, the
auxiliary lane 6, the on-ramp 7 and the off-ramp 8; I-80 has six mainline lanes and the on-ramp 7
merging into lane 6. Ramp lanes are *interim*: a lane change from or to them is not a label
(paper §III-A, authors' code).

Two geometries exist per site. :func:`ngsim_geometry` carries the authors' measured lane borders
for the real recordings; :func:`sim_geometry` is the idealised layout the SUMO networks are built
from (same lane count, lane widths 3.35 m / 3.7 m, same auxiliary / merge spans). ``download``
writes the geometry of the data it produced next to the data (``geometry.json``), so that
``preprocess`` always uses the borders the trajectories were measured against.

highD (``download.source = highd``, :mod:`laneintent.data.sources.highd`) is one site,
:data:`HIGHD_SITE`, whose recordings are the highD recordings' carriageways (``01_upper``,
``01_lower``, ...). Their lanes differ from recording to recording (2 or 3 lanes per direction,
measured markings), so each carries its own geometry, :func:`lane_geometry`, written beside its
trajectories as ``<recording>.geometry.json`` (:func:`recording_geometry_path`); a recording
without one uses the site's ``geometry.json`` (:func:`geometry_for_recording`).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np

from laneintent.errors import DataError

SITES = ("us101", "i80")
"""The NGSIM site keys, in the order used throughout (simulation seeds index into it)."""

HIGHD_SITE = "highd"
"""The site key of highD data: every highD carriageway is a recording of this one site."""

ALL_SITES = (*SITES, HIGHD_SITE)
"""Every site ``base.sites`` accepts."""

NGSIM_LOCATION = {"us101": "us-101", "i80": "i-80"}
"""The portal's ``location`` value per site."""

RECORDINGS = {
    "us101": ("0750am-0805am", "0805am-0820am", "0820am-0835am"),
    "i80": ("0400-0415", "0500-0515", "0515-0530"),
}
"""The three 15-minute periods per site (NGSIM ``trajectories-<period>.txt``), mild → heavy."""


@dataclass(frozen=True)
class Lane:
    """One lane: lateral borders (m from the left road edge) and where along the road it exists.

    ``start``/``end`` bound ``local_y`` (m) where the lane counts as present, which decides the
    static "left/right lane exists" features. ``interim`` lanes (ramps) produce no labels.
    """

    lane_id: int
    left: float
    right: float
    start: float
    end: float
    interim: bool = False

    @property
    def width(self) -> float:
        return self.right - self.left


@dataclass(frozen=True)
class SiteGeometry:
    """Lane layout of one site; see the module docstring."""

    site: str
    length: float
    lanes: tuple[Lane, ...]

    def lane(self, lane_id: int) -> Lane:
        for lane in self.lanes:
            if lane.lane_id == lane_id:
                return lane
        raise KeyError(f"{self.site} has no lane {lane_id}")

    @property
    def lane_ids(self) -> tuple[int, ...]:
        return tuple(lane.lane_id for lane in self.lanes)

    @property
    def interim_lanes(self) -> frozenset[int]:
        return frozenset(lane.lane_id for lane in self.lanes if lane.interim)

    def lane_table(self) -> dict[str, np.ndarray]:
        """Arrays indexed by lane id (0..max id; absent ids are NaN): left, right, width."""
        size = max(self.lane_ids) + 1
        out = {k: np.full(size, np.nan) for k in ("left", "right", "width", "start", "end")}
        for lane in self.lanes:
            for key in ("left", "right", "width", "start", "end"):
                out[key][lane.lane_id] = getattr(lane, key)
        return out

    def neighbours(self, lane_id: int, side: str) -> tuple[int, ...]:
        """Lanes sharing the ``side`` (``"left"`` or ``"right"``) border of ``lane_id``."""
        own = self.lane(lane_id)
        tol = 0.05
        if side == "left":
            return tuple(o.lane_id for o in self.lanes if abs(o.right - own.left) < tol)
        if side == "right":
            return tuple(o.lane_id for o in self.lanes if abs(o.left - own.right) < tol)
        raise ValueError(f"side must be 'left' or 'right', got {side!r}")

    def neighbour_exists(self, lane_ids: np.ndarray, local_y: np.ndarray, side: str) -> np.ndarray:
        """Whether a lane exists beside each (lane, position) on ``side``; shape of ``lane_ids``."""
        lane_ids = np.asarray(lane_ids)
        local_y = np.asarray(local_y, dtype=float)
        exists = np.zeros(lane_ids.shape, dtype=bool)
        for lane in self.lanes:
            here = lane_ids == lane.lane_id
            if not here.any():
                continue
            for other_id in self.neighbours(lane.lane_id, side):
                other = self.lane(other_id)
                exists |= here & (local_y >= other.start) & (local_y <= other.end)
        return exists

    def to_json(self, path: str | Path) -> None:
        from laneintent.artifacts import write_json

        write_json(asdict(self), path)

    @classmethod
    def from_json(cls, path: str | Path) -> SiteGeometry:
        try:
            raw = json.loads(Path(path).read_text())
            lanes = tuple(Lane(**lane) for lane in raw["lanes"])
            return cls(site=raw["site"], length=float(raw["length"]), lanes=lanes)
        except FileNotFoundError:
            raise DataError("geometry file not found", path=path) from None
        except (KeyError, TypeError, ValueError) as exc:
            raise DataError(f"not a site geometry: {exc}", path=path) from None


def _build(site: str, length: float, borders: list[float], spans: dict[int, tuple[float, float]],
           ramps: list[tuple[int, float, float]], ramp_width: float) -> SiteGeometry:
    lanes = []
    for index in range(len(borders) - 1):
        lane_id = index + 1
        start, end = spans.get(lane_id, (0.0, length))
        lanes.append(Lane(lane_id, borders[index], borders[index + 1], start, end))
    edge = borders[-1]
    for lane_id, start, end in ramps:
        lanes.append(Lane(lane_id, edge, edge + ramp_width, start, end, interim=True))
    return SiteGeometry(site=site, length=length, lanes=tuple(lanes))


US101_AUX_SPAN = (157.6, 441.5)
"""US-101: Local_Y (m) where the auxiliary lane 6 runs beside lane 5 (authors' geometry)."""
I80_MERGE_SPAN = (76.6, 243.2)
"""I-80: Local_Y (m) where the on-ramp 7 runs beside lane 6 before merging (authors' geometry)."""
US101_LENGTH = 640.0
I80_LENGTH = 503.0


def ngsim_geometry(site: str) -> SiteGeometry:
    """The authors' measured geometry for the real NGSIM recordings of ``site``."""
    if site == "us101":
        return _build("us101", US101_LENGTH, [0.55, 3.90, 7.26, 10.64, 13.88, 17.54, 19.67],
                      {6: US101_AUX_SPAN},
                      [(7, 0.0, US101_AUX_SPAN[0]), (8, US101_AUX_SPAN[1], US101_LENGTH)], 3.35)
    if site == "i80":
        return _build("i80", I80_LENGTH, [0.03, 3.73, 7.35, 10.97, 14.68, 18.40, 22.64], {},
                      [(7, 0.0, I80_MERGE_SPAN[1])], 3.7)
    raise ValueError(f"unknown site {site!r}; expected one of {SITES}")


def sim_geometry(site: str) -> SiteGeometry:
    """The idealised layout of the simulated site: uniform lanes, same spans as the real one."""
    if site == "us101":
        width, left_edge, n = 3.35, 0.55, 6
        borders = [left_edge + width * k for k in range(n + 1)]
        return _build("us101", US101_LENGTH, borders, {6: US101_AUX_SPAN},
                      [(7, 0.0, US101_AUX_SPAN[0]), (8, US101_AUX_SPAN[1], US101_LENGTH)], width)
    if site == "i80":
        width, left_edge, n = 3.7, 0.03, 6
        borders = [left_edge + width * k for k in range(n + 1)]
        return _build("i80", I80_LENGTH, borders, {}, [(7, 0.0, I80_MERGE_SPAN[1])], width)
    raise ValueError(f"unknown site {site!r}; expected one of {SITES}")


def lane_geometry(site: str, borders: list[float] | tuple[float, ...],
                  length: float) -> SiteGeometry:
    """Plain mainline lanes between ``borders`` (m from the left road edge, increasing), all
    present over ``local_y`` 0..``length``: lane 1 between ``borders[0]`` and ``borders[1]``.

    The geometry of a highD carriageway (no ramps, no auxiliary lanes in the recorded section).
    """
    if len(borders) < 2 or any(left >= right for left, right in pairwise(borders)):
        raise ValueError(f"{site}: lane borders must be at least two increasing values, "
                         f"got {list(borders)}")
    return _build(site, float(length), [float(b) for b in borders], {}, [], 0.0)


def recording_geometry_path(trajectories: str | Path) -> Path:
    """Where the own geometry of the recording ``<site>/<recording>.parquet`` lies:
    ``<site>/<recording>.geometry.json``."""
    path = Path(trajectories)
    return path.with_name(f"{path.stem}.geometry.json")


def geometry_for_recording(trajectories: str | Path) -> SiteGeometry:
    """The geometry of one trajectory file: its own (:func:`recording_geometry_path`) if it has
    one, else the site's ``geometry.json`` beside it."""
    own = recording_geometry_path(trajectories)
    if own.is_file():
        return SiteGeometry.from_json(own)
    return SiteGeometry.from_json(Path(trajectories).parent / "geometry.json")
