"""Per-recording index: rows, tracks, lateral state, lanes and surrounding-vehicle search.

Coordinates follow NGSIM: ``local_x`` is lateral (m from the left road edge, growing to the
right), ``local_y`` longitudinal. In the paper's notation (and in the feature names) *y* is
lateral and *x* longitudinal.

Target-vehicle state (per row)
    ``d_y``: ``2 (local_x - l_left) / l_w - 1`` for the lane of the row (its raw lane id;
    borders from the site geometry), clipped to [-1, 1] as in the paper, so -1/+1 are the left
    and right border of the current lane. ``v_y``: lateral velocity; NGSIM has no lateral
    velocity column, so it is the backward difference of ``local_x`` over the vehicle's own
    track (``(x[i] - x[i-1]) / dt``, causal, so a window never sees frames after ``t``; the
    first row of a track takes the forward difference), or with ``smoothing.method = savgol`` the
    first derivative of a causal Savitzky-Golay fit (polynomial over the last ``window`` frames,
    evaluated at the newest; it then also smooths ``local_x`` for ``y``, ``d_y`` and the lateral
    offsets ``dy``; the first ``window - 1`` rows of a track stay raw). ``v_x``: the NGSIM speed
    column.

Surrounding vehicles (SVs, :meth:`TrajectoryIndex.select_svs`)
    Chosen once, at the last history frame ``t``, among the vehicles with a row at ``t`` whose
    ``local_y`` is within ``sv_range_m`` of the TV's: the nearest vehicle ahead (``preceding``)
    and behind (``following``) in the TV's lane; in each neighbouring lane (lanes sharing the
    TV lane's left/right border, see :meth:`SiteGeometry.neighbours`) the immediate neighbour —
    the vehicle closest along the road, ahead on a tie — and that neighbour's own preceding and
    following vehicle in its lane. Lanes are the raw lane ids of that frame. How the chosen SVs
    become features (and empty slots synthetic vehicles): :mod:`laneintent.data.windows.features`.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from laneintent.config import SmoothingConfig
from laneintent.data.schema import FRAME_PERIOD_S, SV_SLOTS
from laneintent.data.sites import SiteGeometry
from laneintent.errors import DataError

N_SLOTS = len(SV_SLOTS)
LON, LAT, VX, VY = 0, 1, 2, 3
"""Columns of :attr:`TrajectoryIndex.state` (the order of the per-SV features dx, dy, dvx, dvy)."""


class TrajectoryIndex:
    """One recording's trajectories arranged for window building.

    Parameters
    ----------
    table
        Canonical trajectory table of one recording, already validated
        (:func:`laneintent.data.schema.validate_trajectories`): sorted by (vehicle_id, frame).
    geometry
        The site's lane layout (``data/raw/<site>/geometry.json``).
    smoothing
        Optional lateral smoothing (see the module docstring).

    Notes
    -----
    Row arrays have shape ``(R,)``. Rows of a vehicle are contiguous (a *track*); a track
    without missing frames lets "the same vehicle ``b`` frames earlier" be row arithmetic,
    otherwise a per-track frame lookup table is used. Surrounding-vehicle search uses the rows
    sorted by (frame, lane column, ``local_y``), where a lane column groups lanes with the same
    borders (US-101's on- and off-ramp lie in one column).
    """

    def __init__(self, table: pa.Table, geometry: SiteGeometry,
                 smoothing: SmoothingConfig | None = None) -> None:
        if table.num_rows == 0:
            raise DataError("trajectory table has no rows")
        self.geometry = geometry
        self.site = str(table.column("site")[0])
        self.recording = str(table.column("recording")[0])
        self._read_rows(table)
        new_track = self._build_tracks()
        self._build_frame_lookup(new_track)
        lat = self._build_lateral(table, new_track, smoothing or SmoothingConfig())
        self._build_lane_deviation(geometry, lat)
        self._build_columns(geometry)
        self._build_sorted()

    # -- construction steps ---------------------------------------------------------------------

    def _read_rows(self, table: pa.Table) -> None:
        """Row identifiers and the longitudinal state."""
        # Columns as stored (int32 ids and frames, int8 lanes); arithmetic upcasts as needed.
        self.vehicle = _numpy(table, "vehicle_id")
        self.frame = _numpy(table, "frame").astype(np.int64)
        self.lane = _numpy(table, "lane_id")
        self.v_class = _numpy(table, "v_class")
        n = len(self.vehicle)
        self.n_rows = n
        self.state = np.empty((n, 4))
        """``(R, 4)`` float64 rows of :data:`LON`, :data:`LAT`, :data:`VX`, :data:`VY`."""
        self.state[:, LON] = _numpy(table, "local_y")
        self.state[:, VX] = _numpy(table, "speed")
        self.lon = self.state[:, LON]
        self.v_x = self.state[:, VX]

    def _build_tracks(self) -> np.ndarray:
        """Track (contiguous rows of one vehicle) of every row; returns the new-track mask."""
        n = self.n_rows
        new_track = np.ones(n, dtype=bool)
        new_track[1:] = self.vehicle[1:] != self.vehicle[:-1]
        track_start = np.flatnonzero(new_track)
        track_stop = np.append(track_start[1:], n)
        self.track_of_row = np.cumsum(new_track) - 1
        self.track_vehicle = self.vehicle[track_start]
        self.track_start = track_start
        self.track_stop = track_stop
        self.start_row = track_start[self.track_of_row]
        self.last_row = track_stop[self.track_of_row] - 1
        self.track_first_frame = self.frame[track_start]
        return new_track

    def _build_frame_lookup(self, new_track: np.ndarray) -> None:
        """(track, frame) keys of the rows, and a per-track frame table where tracks have gaps."""
        step = np.diff(self.frame)
        self.gapless = bool(np.all((step == 1) | new_track[1:]))
        if not self.gapless:
            span = self.frame[self.track_stop - 1] - self.track_first_frame + 1
            self._lut_offset = np.concatenate([[0], np.cumsum(span)[:-1]])
            self._lut = np.full(int(span.sum()), -1, dtype=np.int64)
            rel = self.frame - self.track_first_frame[self.track_of_row]
            self._lut[self._lut_offset[self.track_of_row] + rel] = np.arange(self.n_rows)
            self._lut_span = span
        self.frame_min = int(self.frame.min())
        self._frame_span = int(self.frame.max()) - self.frame_min + 1
        self._row_key = self.track_of_row * self._frame_span + (self.frame - self.frame_min)

    def _build_lateral(self, table: pa.Table, new_track: np.ndarray,
                       smoothing: SmoothingConfig) -> np.ndarray:
        """Lateral position and velocity into :attr:`state`; returns the lateral positions."""
        lat, v_y = _lateral(_numpy(table, "local_x"), self.frame, new_track, self.track_start,
                            self.track_stop, smoothing)
        self.state[:, LAT] = lat
        self.state[:, VY] = v_y
        self.lat = self.state[:, LAT]
        self.v_y = self.state[:, VY]
        return lat

    def _build_lane_deviation(self, geometry: SiteGeometry, lat: np.ndarray) -> None:
        """Lane borders per lane id and each row's deviation within its lane."""
        lanes = geometry.lane_table()
        self.lane_left = lanes["left"]
        self.lane_width = lanes["width"]
        d_y = 2.0 * (lat - self.lane_left[self.lane]) / self.lane_width[self.lane] - 1.0
        self.d_y = np.clip(d_y, -1.0, 1.0)
        """``(R,)`` lateral deviation within the row's lane, in [-1, 1] (paper eq. 1)."""

    # -- lanes and neighbour search -----------------------------------------------------------

    def _build_columns(self, geometry: SiteGeometry) -> None:
        borders = sorted({(round(lane.left, 3), round(lane.right, 3)) for lane in geometry.lanes})
        column_of_border = {b: i for i, b in enumerate(borders)}
        size = max(geometry.lane_ids) + 1
        col_of_lane = np.full(size, -1, dtype=np.int64)
        for lane in geometry.lanes:
            col_of_lane[lane.lane_id] = column_of_border[(round(lane.left, 3),
                                                          round(lane.right, 3))]
        side_col = {}
        for side in ("left", "right"):
            cols = np.full(len(borders), -1, dtype=np.int64)
            for lane in geometry.lanes:
                found = {int(col_of_lane[o]) for o in geometry.neighbours(lane.lane_id, side)}
                if len(found) > 1:
                    raise ValueError(f"{geometry.site}: lane {lane.lane_id} has lanes of "
                                     f"different widths on its {side}: {sorted(found)}")
                if found:
                    cols[col_of_lane[lane.lane_id]] = found.pop()
            side_col[side] = cols
        self.n_columns = len(borders)
        self.col_of_lane = col_of_lane
        self.left_col = side_col["left"]
        self.right_col = side_col["right"]
        self.col = col_of_lane[self.lane]

    def _build_sorted(self) -> None:
        self._gid = (self.frame - self.frame_min) * self.n_columns + self.col
        self._lon_min = float(self.lon.min())
        # Composite sort key: group (frame, column) first, then local_y within the group.
        self._key_scale = float(np.floor(self.lon.max() - self._lon_min)) + 2.0
        composite = self._gid * self._key_scale + (self.lon - self._lon_min)
        order = np.argsort(composite)  # ties (same lane, frame and local_y) are immaterial
        self._order = order
        self._sorted_key = composite[order]
        self._sorted_lon = self.lon[order]
        self._pos_of_row = np.empty(self.n_rows, dtype=np.int64)
        self._pos_of_row[order] = np.arange(self.n_rows)
        n_groups = self._frame_span * self.n_columns
        # Group g holds the keys in [g * scale, (g + 1) * scale).
        self._group_start = np.searchsorted(self._sorted_key,
                                            np.arange(n_groups + 1) * self._key_scale)
    # -- lookups --------------------------------------------------------------------------------

    def rows_at(self, vehicle_id: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Row of each (vehicle id, frame), -1 where there is none; shape of the inputs."""
        vehicle_id = np.asarray(vehicle_id, dtype=np.int64)
        frame = np.asarray(frame, dtype=np.int64)
        track = np.searchsorted(self.track_vehicle, vehicle_id)
        track_c = np.minimum(track, len(self.track_vehicle) - 1)
        known = self.track_vehicle[track_c] == vehicle_id
        rel = frame - self.frame_min
        in_span = (rel >= 0) & (rel < self._frame_span)
        key = track_c * self._frame_span + np.where(in_span, rel, 0)
        pos = np.minimum(np.searchsorted(self._row_key, key), self.n_rows - 1)
        found = known & in_span & (self._row_key[pos] == key)
        return np.where(found, pos, -1)

    def rows_back(self, end_rows: np.ndarray, back: np.ndarray) -> np.ndarray:
        """Row of the same vehicle ``back`` frames before each end row, -1 if absent.

        ``end_rows`` shape ``(n, S)``, ``back`` shape ``(T,)`` (non-negative); result
        ``(n, T, S)``.
        """
        end_rows = np.asarray(end_rows, dtype=np.int64)[:, None, :]
        back = np.asarray(back, dtype=np.int64)[None, :, None]
        if self.gapless:
            rows = end_rows - back
            return np.where(rows >= self.start_row[end_rows], rows, -1)
        track = self.track_of_row[end_rows]
        rel = self.frame[end_rows] - back - self.track_first_frame[track]
        ok = (rel >= 0) & (rel < self._lut_span[track])
        rows = self._lut[self._lut_offset[track] + np.where(ok, rel, 0)]
        return np.where(ok, rows, -1)

    def last_row_until(self, rows: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Last row of each row's vehicle with a frame <= ``frame`` (at least ``rows``)."""
        key = self.track_of_row[rows] * self._frame_span + (frame - self.frame_min)
        pos = np.searchsorted(self._row_key, key, side="right") - 1
        return np.clip(pos, rows, self.last_row[rows])

    def history_complete(self, rows: np.ndarray, history_frames: int) -> np.ndarray:
        """Whether each row's vehicle has all ``history_frames`` frames up to the row."""
        rows = np.asarray(rows, dtype=np.int64)
        first = rows - (history_frames - 1)
        ok = first >= self.start_row[rows]
        first = np.where(ok, first, rows)
        return ok & (self.frame[rows] - self.frame[first] == history_frames - 1)

    def select_svs(self, rows: np.ndarray, sv_range_m: float) -> np.ndarray:
        """Rows of the 8 surrounding vehicles at each TV row, -1 for none; shape ``(8, n)``.

        Slot order :data:`laneintent.data.schema.SV_SLOTS`; selection rules in the module docstring.
        """
        rows = np.asarray(rows, dtype=np.int64)
        n = len(rows)
        last = self.n_rows - 1
        out = np.full((N_SLOTS, n), -1, dtype=np.int64)
        lon_tv = self.lon[rows]
        frame_idx = self.frame[rows] - self.frame_min

        gid = self._gid[rows]
        start, stop = self._group_start[gid], self._group_start[gid + 1]
        pos = self._pos_of_row[rows]
        out[0] = np.where(pos + 1 < stop, self._order[np.minimum(pos + 1, last)], -1)
        out[1] = np.where(pos - 1 >= start, self._order[np.maximum(pos - 1, 0)], -1)

        col = self.col[rows]
        for side_cols, first_slot in ((self.left_col, 2), (self.right_col, 5)):
            side = side_cols[col]
            has = side >= 0
            gid = frame_idx * self.n_columns + np.where(has, side, 0)
            start, stop = self._group_start[gid], self._group_start[gid + 1]
            query = gid * self._key_scale + (lon_tv - self._lon_min)
            ahead = np.searchsorted(self._sorted_key, query)
            behind = ahead - 1
            ahead_ok = has & (ahead < stop)
            behind_ok = has & (behind >= start)
            d_ahead = self._sorted_lon[np.minimum(ahead, last)] - lon_tv
            d_behind = lon_tv - self._sorted_lon[np.maximum(behind, 0)]
            pick_ahead = ahead_ok & (~behind_ok | (d_ahead <= d_behind))
            neighbour = np.where(pick_ahead, ahead, behind)
            found = ahead_ok | behind_ok
            slots = (
                (neighbour, found),
                (neighbour + 1, found & (neighbour + 1 < stop)),
                (neighbour - 1, found & (neighbour - 1 >= start)),
            )
            for offset, (position, ok) in enumerate(slots):
                out[first_slot + offset] = np.where(
                    ok, self._order[np.clip(position, 0, last)], -1)

        real = out >= 0
        far = np.abs(self.lon[np.where(real, out, 0)] - lon_tv[None, :]) > sv_range_m
        out[real & far] = -1
        return out


def _numpy(table: pa.Table, name: str) -> np.ndarray:
    """One column as a numpy array (zero-copy for a single chunk)."""
    column = table.column(name)
    if column.num_chunks == 1:
        return column.chunk(0).to_numpy()
    return column.to_numpy()


def _lateral(local_x: np.ndarray, frame: np.ndarray, new_track: np.ndarray,
             track_start: np.ndarray, track_stop: np.ndarray,
             smoothing: SmoothingConfig) -> tuple[np.ndarray, np.ndarray]:
    """Lateral position and velocity per row, shape ``(R,)`` each (see the module docstring)."""
    n = len(local_x)
    v_y = np.zeros(n)
    if n > 1:
        dt = np.maximum(np.diff(frame), 1) * FRAME_PERIOD_S
        backward = np.diff(local_x) / dt
        v_y[1:] = np.where(new_track[1:], 0.0, backward)
        # First row of a track (of at least two rows): the forward difference.
        first = track_start[(track_stop - track_start) > 1]
        v_y[first] = v_y[first + 1]
    lat = local_x
    if smoothing.method == "savgol":
        from scipy.signal import savgol_coeffs

        # A causal fit: the polynomial over the last ``window`` frames, evaluated at the newest
        # one, so a window's features never depend on frames after its last history frame.
        width = smoothing.window
        position = savgol_coeffs(width, smoothing.order, pos=width - 1, use="dot")
        velocity = savgol_coeffs(width, smoothing.order, deriv=1, delta=FRAME_PERIOD_S,
                                 pos=width - 1, use="dot")
        lat = local_x.copy()
        for start, stop in zip(track_start, track_stop, strict=True):
            if stop - start < width:
                continue  # too short to fit: keep the raw track
            segment = local_x[start:stop]
            # Rows before the first full fit keep their raw values.
            lat[start + width - 1:stop] = np.correlate(segment, position, mode="valid")
            v_y[start + width - 1:stop] = np.correlate(segment, velocity, mode="valid")
    return lat, v_y


__all__ = ["LAT", "LON", "N_SLOTS", "VX", "VY", "TrajectoryIndex"]
