"""Observation windows: labels, TTLC, surrounding vehicles and features (paper §III-A/§III-B).

This is the one window builder of the project. :class:`TrajectoryIndex` prepares one recording
(a canonical trajectory table, :data:`laneintent.schema.TRAJECTORY_SCHEMA`) for fast lookups;
:func:`build_windows` turns arbitrary (vehicle, last frame) requests into feature arrays — what
``predict`` and the baselines use — and :func:`extract_windows` finds the labelled requests of a
recording (lane changes, lane keeping, TTLC, split) and builds them chunk by chunk for the
``preprocess`` stage. Everything is vectorised over windows: frame-indexed row arithmetic and
sorted-key searches, never a per-window DataFrame filter.

Coordinates follow NGSIM: ``local_x`` is lateral (m from the left road edge, growing to the
right), ``local_y`` longitudinal. In the paper's notation (and in the feature names) *y* is
lateral and *x* longitudinal.

Window
    A window is identified by its target vehicle (TV) and its last history frame ``t``. Its
    ``history_frames`` frames ``t - history_frames + 1 .. t`` are downsampled by ``downsample``
    keeping the last frame: time step ``k`` (0 = oldest) is frame
    ``t - (T - 1 - k) * downsample``, ``T = (history_frames - 1) // downsample + 1`` (20 with the
    defaults: frames ``t - 38, t - 36, ..., t``).

Target-vehicle features (per time step)
    ``y``: ``local_x`` minus its value at step 0 (so ``y[0] = 0``). ``d_y``:
    ``2 (local_x - l_left) / l_w - 1`` for the lane the TV is in at that step (its raw lane id;
    borders from the site geometry), clipped to [-1, 1] as in the paper, so -1/+1 are the left
    and right border of the current lane. ``v_y``: lateral velocity; NGSIM has no lateral
    velocity column, so it is the backward difference of ``local_x`` over the vehicle's own
    track (``(x[i] - x[i-1]) / dt``, causal, so a window never sees frames after ``t``; the
    first row of a track takes the forward difference), or with ``smoothing.method = savgol`` the
    first derivative of a causal Savitzky-Golay fit (polynomial over the last ``window`` frames,
    evaluated at the newest; it then also smooths ``local_x`` for ``y``, ``d_y`` and the lateral
    offsets ``dy``; the first ``window - 1`` rows of a track stay raw). ``v_x``: the NGSIM speed
    column.

Surrounding vehicles (SVs)
    Chosen once, at the last history frame ``t``, among the vehicles with a row at ``t`` whose
    ``local_y`` is within ``sv_range_m`` of the TV's: the nearest vehicle ahead (``preceding``)
    and behind (``following``) in the TV's lane; in each neighbouring lane (lanes sharing the
    TV lane's left/right border, see :meth:`SiteGeometry.neighbours`) the immediate neighbour —
    the vehicle closest along the road, ahead on a tie — and that neighbour's own preceding and
    following vehicle in its lane. Lanes are the raw lane ids of that frame. The SV set is fixed
    for the whole window: an SV that entered the scene (or has a tracking gap) after the window
    start has no row at the earlier steps; those steps are filled by extrapolating backwards
    from its next observed step with constant relative velocity (``dx`` and ``dy`` move with
    ``dvx``/``dvy``, which are held). Vehicles that left the scene before ``t`` are not SVs.
    An empty or out-of-range slot is a *synthetic* vehicle moving with the TV: ``dvx = dvy = 0``,
    ``dx`` = ``synthetic_ahead_m`` (preceding slots), ``synthetic_behind_m`` (following slots)
    or ``synthetic_beside_m`` (immediate neighbours), ``dy`` = ``synthetic_lateral_lanes`` lane
    widths of the TV's lane to the left (negative) or right, 0 in the own lane. Its id is -1.
    SV features are SV minus TV at each step: ``dx`` (``local_y``), ``dy`` (``local_x``),
    ``dvx``, ``dvy``.

Static features (one-hot, at ``t``)
    Vehicle class M/A/T, left lane exists, right lane exists — from the site geometry at the
    TV's lane and ``local_y`` (:meth:`SiteGeometry.neighbour_exists`), so the auxiliary lane of
    US-101 and the merge lane of I-80 count only where they run beside the TV.

Labels (see :func:`label_windows`)
    Lanes for labels are the *settled* lanes (:func:`laneintent.lanechanges.settled_lanes`,
    flicker shorter than ``min_dwell_s`` removed); lane-change events are changes between two
    non-interim lanes (:func:`laneintent.lanechanges.find_lane_changes`). A window ending at
    ``t`` is LCL/LCR when the next event of its vehicle after ``t`` lies at most ``horizon_s``
    ahead (TTLC = its frame minus ``t``, in s) and the settled lane at the end of the horizon
    (or at the track's last frame, if earlier) lies left/right of the lane at ``t``; it is LK when
    the settled lane stays the same over the whole, fully observed horizon (TTLC =
    ``lk_ttlc_s``). Windows whose vehicle returns to its lane, or passes an on/off-ramp lane,
    within the horizon are neither and are dropped; windows ending on a ramp lane are none.
    Dropped lane-change candidates are counted per :data:`SKIP_REASONS` in the report.
"""

from __future__ import annotations

import collections
import concurrent.futures
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, TypeVar

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from laneintent.config import PreprocessConfig, SmoothingConfig
from laneintent.errors import DataError
from laneintent.labels import CLASS_NAMES, LCL, LCR, LK
from laneintent.lanechanges import LEFT, lane_changes_from_settled, settled_lanes
from laneintent.schema import (
    FEATURE_NAMES,
    FRAME_PERIOD_S,
    STATIC_NAMES,
    SV_SLOTS,
    validate_trajectories,
    window_schema,
)
from laneintent.sites import SiteGeometry
from laneintent.split import rng_for, split_vehicles

_T = TypeVar("_T")
N_FEATURES = len(FEATURE_NAMES)
N_SLOTS = len(SV_SLOTS)
N_STATIC = len(STATIC_NAMES)
SYNTHETIC_ID = -1
"""``sv_<slot>`` value of a synthetic surrounding vehicle."""
LON, LAT, VX, VY = 0, 1, 2, 3
"""Columns of :attr:`TrajectoryIndex.state` (the order of the per-SV features dx, dy, dvx, dvy)."""

_SLOT_SIDE = np.array([0 if s in ("preceding", "following") else
                       (-1 if s.startswith("left") else 1) for s in SV_SLOTS])
"""Per slot: 0 own lane, -1 left lane, +1 right lane."""
_SLOT_AHEAD = np.array([s.endswith("preceding") for s in SV_SLOTS])
_SLOT_BEHIND = np.array([s.endswith("following") for s in SV_SLOTS])

SKIP_REASONS = (
    "short_history",
    "interim_lane",
    "returned_within_horizon",
    "reversed_within_horizon",
)
"""Why a lane-change window candidate is dropped: the TV's track does not cover the whole
history (it entered the scene less than ``history_frames`` before, or a gap); the TV is not in
the event's origin lane at ``t`` (it was still on a ramp); it is back in its lane at the end of
the horizon; or it ends up on the other side."""


def _steps_back(config: PreprocessConfig) -> np.ndarray:
    """Frames between each time step and the last history frame, shape ``(T,)``, oldest first."""
    return np.arange(config.steps - 1, -1, -1, dtype=np.int64) * config.downsample


# ---------------------------------------------------------------------------------------------
# Per-recording index


class TrajectoryIndex:
    """One recording's trajectories arranged for window building.

    Parameters
    ----------
    table
        Canonical trajectory table of one recording, already validated
        (:func:`laneintent.schema.validate_trajectories`): sorted by (vehicle_id, frame).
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
        step = np.diff(self.frame)
        self.gapless = bool(np.all((step == 1) | new_track[1:]))
        if not self.gapless:
            span = self.frame[track_stop - 1] - self.track_first_frame + 1
            self._lut_offset = np.concatenate([[0], np.cumsum(span)[:-1]])
            self._lut = np.full(int(span.sum()), -1, dtype=np.int64)
            rel = self.frame - self.track_first_frame[self.track_of_row]
            self._lut[self._lut_offset[self.track_of_row] + rel] = np.arange(n)
            self._lut_span = span
        self.frame_min = int(self.frame.min())
        self._frame_span = int(self.frame.max()) - self.frame_min + 1
        self._row_key = self.track_of_row * self._frame_span + (self.frame - self.frame_min)

        lat, v_y = _lateral(_numpy(table, "local_x"), self.frame, new_track, track_start,
                            track_stop, smoothing or SmoothingConfig())
        self.state[:, LAT] = lat
        self.state[:, VY] = v_y
        self.lat = self.state[:, LAT]
        self.v_y = self.state[:, VY]

        lanes = geometry.lane_table()
        self.lane_left = lanes["left"]
        self.lane_width = lanes["width"]
        d_y = 2.0 * (lat - self.lane_left[self.lane]) / self.lane_width[self.lane] - 1.0
        self.d_y = np.clip(d_y, -1.0, 1.0)
        """``(R,)`` lateral deviation within the row's lane, in [-1, 1] (paper eq. 1)."""
        self._build_columns(geometry)
        self._build_sorted()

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

        Slot order :data:`laneintent.schema.SV_SLOTS`; selection rules in the module docstring.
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


# ---------------------------------------------------------------------------------------------
# Building windows


@dataclass(frozen=True)
class Windows:
    """Feature arrays of ``n`` windows."""

    rows: np.ndarray
    """TV row of each window, ``(n,)``."""
    features: np.ndarray
    """``(n, T, 36)`` float32, C-contiguous; features in :data:`~laneintent.schema.FEATURE_NAMES`
    order."""
    static: np.ndarray
    """``(n, 7)`` int8 one-hot, :data:`~laneintent.schema.STATIC_NAMES`."""
    sv_ids: np.ndarray
    """``(n, 8)`` vehicle id per :data:`~laneintent.schema.SV_SLOTS`; -1 synthetic."""

    def __len__(self) -> int:
        return len(self.rows)


def _complete(index: TrajectoryIndex, rows: np.ndarray, config: PreprocessConfig) -> np.ndarray:
    """Whether each TV row has rows at all sampled steps of its window; ``(n,)``."""
    ok = rows >= 0
    if ok.any():
        back = index.rows_back(rows[ok][:, None], _steps_back(config))
        ok[ok] = np.all(back >= 0, axis=(1, 2))
    return ok


def build_windows(index: TrajectoryIndex, vehicle_id: np.ndarray | Sequence[int],
                  frame: np.ndarray | Sequence[int], config: PreprocessConfig) -> Windows:
    """Windows for arbitrary (vehicle id, last history frame) requests, shape ``(n,)`` each.

    The TV must have a row at every time step of the window (its track covers the sampled
    history); a request that does not is a :class:`~laneintent.errors.DataError` naming it —
    check beforehand with :func:`buildable`.
    """
    vehicle_id = np.asarray(vehicle_id, dtype=np.int64)
    frame = np.asarray(frame, dtype=np.int64)
    rows = index.rows_at(vehicle_id, frame)
    ok = _complete(index, rows, config)
    if not ok.all():
        i = int(np.flatnonzero(~ok)[0])
        raise DataError(
            f"vehicle {vehicle_id[i]} has no row at frame {frame[i]} or at one of the "
            f"{config.steps} sampled history frames before it",
            path=f"{index.site}/{index.recording}")
    return build_rows(index, rows, config)


def buildable(index: TrajectoryIndex, vehicle_id: np.ndarray | Sequence[int],
              frame: np.ndarray | Sequence[int], config: PreprocessConfig) -> np.ndarray:
    """Whether :func:`build_windows` accepts each request; boolean ``(n,)``."""
    return _complete(index, index.rows_at(vehicle_id, frame), config)


_BLOCK = 256
"""Windows per inner block of :func:`build_rows`: small enough for its float64 scratch (1.3 MB)
and temporaries to stay in the CPU cache (1.6x faster than 2048 here), large enough that
per-call overhead does not matter."""
_LOCAL = threading.local()


def _thread_scratch(shape: tuple[int, ...]) -> np.ndarray:
    """A float64 array of ``shape`` kept per thread and reused across calls.

    Fresh large allocations cost page faults on every call (slow on virtual machines); a
    window builder calls this once per chunk with the same shape.
    """
    size = int(np.prod(shape))
    buffer = getattr(_LOCAL, "scratch", None)
    if buffer is None or buffer.size < size:
        buffer = np.empty(size)
        _LOCAL.scratch = buffer
    return buffer[:size].reshape(shape)


def build_rows(index: TrajectoryIndex, rows: np.ndarray, config: PreprocessConfig,
               out: np.ndarray | None = None) -> Windows:
    """Windows ending at the given TV rows (every sampled step must exist), shape ``(n,)``.

    ``out``, if given, is the float32 ``(n, T, 36)`` C-contiguous array to fill.
    """
    rows = np.asarray(rows, dtype=np.int64)
    n = len(rows)
    steps = config.steps
    features = np.empty((n, steps, N_FEATURES), dtype=np.float32) if out is None else out
    if (features.shape != (n, steps, N_FEATURES) or features.dtype != np.float32
            or not features.flags.c_contiguous):
        raise ValueError(f"out must be C-contiguous float32 of shape {(n, steps, N_FEATURES)}")
    sv = index.select_svs(rows, config.sv_range_m).T  # (n, 8)
    synthetic = _synthetic_offsets(index, rows, config)  # (n, 8, 4)
    back = _steps_back(config)
    scratch = _thread_scratch((min(n, _BLOCK), steps, N_SLOTS, 4))
    for lo in range(0, n, _BLOCK):
        hi = min(lo + _BLOCK, n)
        _fill_block(index, rows[lo:hi], sv[lo:hi], synthetic[lo:hi], back, config,
                    features[lo:hi], scratch[: hi - lo])

    static = np.zeros((n, N_STATIC), dtype=np.int8)
    vclass = index.v_class[rows]
    static[np.arange(n), np.clip(vclass - 1, 0, 2)] = 1
    lane_now, lon_now = index.lane[rows], index.lon[rows]
    left = index.geometry.neighbour_exists(lane_now, lon_now, "left")
    right = index.geometry.neighbour_exists(lane_now, lon_now, "right")
    static[:, 3], static[:, 4] = ~left, left
    static[:, 5], static[:, 6] = ~right, right

    sv_ids = np.where(sv >= 0, index.vehicle[np.maximum(sv, 0)], SYNTHETIC_ID)
    return Windows(rows=rows, features=features, static=static,
                   sv_ids=sv_ids.astype(np.int32))


def _synthetic_offsets(index: TrajectoryIndex, rows: np.ndarray,
                       config: PreprocessConfig) -> np.ndarray:
    """Relative state (dx, dy, dvx, dvy) of a synthetic vehicle per window and slot, (n, 8, 4)."""
    width = index.lane_width[index.lane[rows]]
    out = np.zeros((len(rows), N_SLOTS, 4))
    out[:, _SLOT_AHEAD, LON] = config.synthetic_ahead_m
    out[:, _SLOT_BEHIND, LON] = config.synthetic_behind_m
    out[:, ~(_SLOT_AHEAD | _SLOT_BEHIND), LON] = config.synthetic_beside_m
    out[:, :, LAT] = _SLOT_SIDE[None, :] * config.synthetic_lateral_lanes * width[:, None]
    return out


def _fill_block(index: TrajectoryIndex, rows: np.ndarray, sv: np.ndarray, synthetic: np.ndarray,
                back: np.ndarray, config: PreprocessConfig, out: np.ndarray,
                scratch: np.ndarray) -> None:
    """Features of one block of windows into ``out`` ``(b, T, 36)``; see :func:`build_rows`."""
    steps = len(back)
    tv = index.rows_back(rows[:, None], back)[:, :, 0]  # (b, T)
    if (tv < 0).any():
        raise ValueError("build_rows: a TV lacks a row at a sampled history frame")
    # One gather of the 4-wide row state (LON, LAT, VX, VY) per vehicle and step.
    tv_state = np.take(index.state, tv, axis=0)  # (b, T, 4)
    lat = tv_state[:, :, LAT]
    out[:, :, 0] = lat - lat[:, :1]
    out[:, :, 1] = np.take(index.d_y, tv)
    out[:, :, 2] = tv_state[:, :, VY]
    out[:, :, 3] = tv_state[:, :, VX]

    # All 8 SVs at once: (b, T, 8) rows -> (b, T, 8, 4) states; features 4..35 are exactly
    # 8 groups of (dx, dy, dvx, dvy), so the difference is written straight into ``out``.
    b = len(rows)
    real = sv >= 0
    end = np.where(real, sv, rows[:, None])  # synthetic slots read the TV: difference 0
    if index.gapless:
        # Row arithmetic; steps before the track's first row are clamped to it (any valid
        # row: they are replaced by the extrapolation below).
        first = index.start_row[end]
        missing = back[None, :, None] > (end - first)[:, None, :]
        r = end[:, None, :] - back[None, :, None]
        np.maximum(r, first[:, None, :], out=r)
    else:
        r = index.rows_back(end, back)
        missing = r < 0
        r = np.where(missing, end[:, None, :], r)
    any_missing = bool(missing.any())
    delta = np.take(index.state, r, axis=0, out=scratch)
    # The TV state repeated per slot, so the subtraction runs over contiguous memory (a
    # broadcast over the slot axis is 2x slower).
    tv_per_slot = np.repeat(tv_state.reshape(-1, 4), N_SLOTS, axis=0).reshape(delta.shape)
    np.subtract(delta, tv_per_slot, out=delta)
    if any_missing:
        # The SV entered the scene (or has a gap) during the window: extrapolate backwards
        # from its next observed step with constant relative velocity. The last step is always
        # observed (the SV was chosen there).
        pw, ps = np.nonzero(missing.any(axis=1))
        relative = delta[pw, :, ps, :]  # (p, T, 4)
        step = np.arange(steps)[None, :]
        observed_at = np.where(missing[pw, :, ps], steps - 1, step)
        nxt = np.minimum.accumulate(observed_at[:, ::-1], axis=1)[:, ::-1]
        flat = (np.arange(len(pw))[:, None] * steps + nxt).ravel()
        source = np.take(relative.reshape(-1, 4), flat, axis=0).reshape(relative.shape)
        gap_s = (nxt - step) * (config.downsample * FRAME_PERIOD_S)
        source[..., LON] -= source[..., VX] * gap_s
        source[..., LAT] -= source[..., VY] * gap_s
        delta[pw, :, ps, :] = source
    if not real.all():
        # Synthetic slots gathered the TV itself (difference 0): add their fixed offsets.
        delta += np.where(real[:, :, None], 0.0, synthetic)[:, None]
    out.reshape(b, steps, 1 + N_SLOTS, 4)[:, :, 1:, :] = delta


# ---------------------------------------------------------------------------------------------
# Labels


@dataclass(frozen=True)
class LabelledRows:
    """The labelled windows of a recording, sorted by TV row; arrays of shape ``(n,)``."""

    rows: np.ndarray
    label_code: np.ndarray
    ttlc: np.ndarray
    report: dict[str, object] = field(default_factory=dict)


def label_windows(index: TrajectoryIndex, config: PreprocessConfig,
                  rng: np.random.Generator) -> LabelledRows:
    """Which windows of a recording to take, with label and TTLC (rules: module docstring).

    LC windows end at ``t = F - 1, F - 1 - s, ...`` (``s = lc_stride_frames``) before each
    lane-change frame ``F`` while ``F - t <= horizon`` and ``t`` is not before the vehicle's
    previous lane change; TTLC = ``(F - t) * 0.1`` s. LK windows lie on a grid of
    ``lk_stride_frames`` frames per vehicle, counted from its first frame with a full history;
    a random ``round(lk_keep * n)`` of them is kept. The report counts events and dropped
    candidates per :data:`SKIP_REASONS`.
    """
    history, horizon = config.history_frames, config.horizon_frames
    interim = np.array(sorted(index.geometry.interim_lanes), dtype=np.int64)
    settled = settled_lanes(index.vehicle, index.lane, config.min_dwell_frames)
    events = lane_changes_from_settled(index.vehicle, index.frame, settled,
                                       index.geometry.interim_lanes)
    n_events = len(events)
    rows_all = np.arange(index.n_rows)
    history_ok = index.history_complete(rows_all, history)

    # --- lane changes -----------------------------------------------------------------------
    event_track = index.track_of_row[events.row]
    previous_frame = np.full(n_events, np.iinfo(np.int64).min // 2)
    if n_events > 1:
        same = event_track[1:] == event_track[:-1]
        previous_frame[1:] = np.where(same, events.frame[:-1], previous_frame[1:])
    ahead = np.arange(1, horizon + 1, config.lc_stride_frames, dtype=np.int64)
    end_frame = events.frame[:, None] - ahead[None, :]  # (E, K)
    in_segment = end_frame >= previous_frame[:, None]
    event_of = np.broadcast_to(np.arange(n_events)[:, None], end_frame.shape)
    ev = event_of[in_segment]
    t = end_frame[in_segment]
    ttlc_frames = events.frame[ev] - t
    rows = index.rows_at(events.vehicle_id[ev], t)
    reason = np.full(len(ev), -1, dtype=np.int64)
    have_row = rows >= 0
    safe = np.where(have_row, rows, events.row[ev])
    reason[~have_row | ~history_ok[safe]] = 0
    from_lane = events.from_lane[ev]
    reason[(reason < 0) & (settled[safe] != from_lane)] = 1
    horizon_row = index.last_row_until(safe, t + horizon)
    relation = np.sign(settled[horizon_row] - settled[safe])
    direction = events.direction[ev].astype(np.int64)
    reason[(reason < 0) & (relation == 0)] = 2
    reason[(reason < 0) & (relation != 0) & (relation != direction)] = 3
    keep = reason < 0
    lc_rows = rows[keep]
    lc_label = np.where(direction[keep] == LEFT, LCL, LCR).astype(np.int8)
    lc_ttlc = ttlc_frames[keep]

    windows_per_event = np.bincount(ev[keep], minlength=n_events)
    first_candidate = np.flatnonzero(np.r_[True, ev[1:] != ev[:-1]]) if len(ev) else ev
    event_reason = np.full(n_events, -1, dtype=np.int64)
    event_reason[ev[first_candidate]] = reason[first_candidate]
    skipped = windows_per_event == 0

    # --- lane keeping -----------------------------------------------------------------------
    run = np.cumsum(np.r_[True, (settled[1:] != settled[:-1])
                          | (index.vehicle[1:] != index.vehicle[:-1])])
    later = np.minimum(rows_all + horizon, index.n_rows - 1)
    horizon_ok = ((rows_all + horizon <= index.last_row)
                  & (index.frame[later] - index.frame == horizon))
    same_lane = horizon_ok & (run[later] == run)
    grid = (index.frame - index.track_first_frame[index.track_of_row] - (history - 1))
    on_grid = grid % config.lk_stride_frames == 0
    lk_candidates = np.flatnonzero(history_ok & same_lane & on_grid & ~np.isin(settled, interim))
    n_keep = int(np.rint(config.lk_keep * len(lk_candidates)))
    if n_keep < len(lk_candidates):
        lk_rows = np.sort(rng.choice(lk_candidates, size=n_keep, replace=False))
    else:
        lk_rows = lk_candidates

    all_rows = np.concatenate([lc_rows, lk_rows])
    label = np.concatenate([lc_label, np.full(len(lk_rows), LK, dtype=np.int8)])
    ttlc_tenths = np.concatenate([lc_ttlc, np.full(len(lk_rows), round(config.lk_ttlc_s * 10))])
    order = np.argsort(all_rows, kind="stable")
    all_rows, label, ttlc_tenths = all_rows[order], label[order], ttlc_tenths[order]
    if len(all_rows) > 1 and np.any(all_rows[1:] == all_rows[:-1]):  # pragma: no cover
        raise AssertionError("a window was labelled twice")

    dropped = {name: int(np.sum(reason == i)) for i, name in enumerate(SKIP_REASONS)}
    skipped_by = {name: int(np.sum(skipped & (event_reason == i)))
                  for i, name in enumerate(SKIP_REASONS)}
    report = {
        "events_left": events.n_left,
        "events_right": events.n_right,
        "events_used": int(np.sum(~skipped)),
        "events_skipped": skipped_by,
        "lc_windows_dropped": dropped,
        "lk_candidates": len(lk_candidates),
        "windows": {lab: int(np.sum(label == code)) for code, lab in enumerate(CLASS_NAMES)},
    }
    return LabelledRows(rows=all_rows, label_code=label,
                        ttlc=(ttlc_tenths / 10.0).astype(np.float32), report=report)


# ---------------------------------------------------------------------------------------------
# Labelled extraction of a recording, as Arrow tables


class RecordingWindows:
    """The labelled windows of one recording; :meth:`table` builds any slice of them.

    Built by :func:`extract_windows`. ``is_test`` marks the test split per window.
    """

    def __init__(self, index: TrajectoryIndex, labelled: LabelledRows, is_test: np.ndarray,
                 config: PreprocessConfig) -> None:
        self.index = index
        self.labelled = labelled
        self.is_test = is_test
        self.config = config
        self.schema = window_schema(config.steps, config.feature_layout)

    def __len__(self) -> int:
        return len(self.labelled.rows)

    @property
    def report(self) -> dict[str, object]:
        report = dict(self.labelled.report)
        report["test_windows"] = int(self.is_test.sum())
        report["vehicles_train"] = len(np.unique(
            self.index.vehicle[self.labelled.rows[~self.is_test]]))
        report["vehicles_test"] = len(np.unique(
            self.index.vehicle[self.labelled.rows[self.is_test]]))
        return report

    def table(self, start: int = 0, stop: int | None = None,
              out: np.ndarray | None = None) -> pa.Table:
        """Window table (:func:`laneintent.schema.window_schema`) of windows ``start:stop``.

        ``out``: optional float32 ``(stop - start, T, 36)`` buffer for the features, which the
        binary layout's table then references (no copy).
        """
        stop = len(self) if stop is None else min(stop, len(self))
        rows = self.labelled.rows[start:stop]
        built = build_rows(self.index, rows, self.config, out=out)
        n = len(rows)
        index = self.index
        label = self.labelled.label_code[start:stop]
        arrays: list[pa.Array] = [
            pa.repeat(pa.scalar(index.site), n),
            pa.repeat(pa.scalar(index.recording), n),
            pa.array(index.vehicle[rows].astype(np.int32)),
            pa.array(index.frame[rows].astype(np.int32)),
            _strings(label, CLASS_NAMES),
            pa.array(label),
            pa.array(self.labelled.ttlc[start:stop]),
            _strings(self.is_test[start:stop].astype(np.int8), ("train", "test")),
            pa.array(index.lane[rows].astype(np.int8)),
            pa.array(index.lon[rows].astype(np.float32)),
        ]
        arrays += [pa.array(built.sv_ids[:, s]) for s in range(N_SLOTS)]
        arrays += [pa.array(built.static[:, s]) for s in range(N_STATIC)]
        arrays += _feature_arrays(built.features, self.config.feature_layout)
        return pa.Table.from_arrays(arrays, schema=self.schema)

    def tables(self, chunk: int, workers: int = 1,
               pool: FeatureBuffers | None = None) -> Iterator[pa.Table]:
        """The windows as consecutive tables of ``chunk`` rows, built by ``workers`` threads.

        Order is always that of the windows; at most ``workers + 1`` chunks are in memory.
        With a ``pool``, feature memory is recycled: a yielded table is valid only until the
        next one is requested (what a writer that consumes each table at once needs).
        """
        bounds = [(s, min(s + chunk, len(self))) for s in range(0, len(self), chunk)]
        steps = self.config.steps

        def build(bound: tuple[int, int]) -> tuple[pa.Table, np.ndarray | None]:
            buffer = None if pool is None else pool.acquire(bound[1] - bound[0], steps)
            return self.table(*bound, out=buffer), buffer

        for table, buffer in _ordered_map(build, bounds, workers):
            yield table
            if pool is not None and buffer is not None:
                del table
                pool.release(buffer)


class FeatureBuffers:
    """A small free list of float32 ``(n, T, 36)`` feature buffers (see ``tables``)."""

    def __init__(self) -> None:
        self._free: list[np.ndarray] = []
        self._lock = threading.Lock()

    def acquire(self, n: int, steps: int) -> np.ndarray:
        with self._lock:
            for i, base in enumerate(self._free):
                if base.shape[1] == steps and base.shape[0] >= n:
                    return self._free.pop(i)[:n]
        return np.empty((n, steps, N_FEATURES), dtype=np.float32)

    def release(self, buffer: np.ndarray) -> None:
        base = buffer if buffer.base is None else buffer.base
        with self._lock:
            self._free.append(base)


def _strings(codes: np.ndarray, names: Sequence[str]) -> pa.Array:
    """``names[codes]`` as an Arrow string array, built from buffers (no per-value work)."""
    encoded = [name.encode() for name in names]
    lengths = np.array([len(e) for e in encoded], dtype=np.int32)
    width = int(lengths.max())
    table = np.zeros((len(names), width), dtype=np.uint8)
    for i, e in enumerate(encoded):
        table[i, : len(e)] = np.frombuffer(e, dtype=np.uint8)
    codes = np.asarray(codes, dtype=np.intp)
    offsets = np.zeros(len(codes) + 1, dtype=np.int32)
    np.cumsum(lengths[codes], out=offsets[1:])
    used = np.arange(width)[None, :] < lengths[codes][:, None]
    data = table[codes][used]
    return pa.StringArray.from_buffers(len(codes), pa.py_buffer(offsets), pa.py_buffer(data))


def _feature_arrays(features: np.ndarray, layout: str) -> list[pa.Array]:
    """Arrow arrays of ``(n, T, 36)`` float32 features in the given layout (zero-copy binary)."""
    n, steps, n_features = features.shape
    if layout == "binary":
        width = steps * n_features * 4
        data = np.ascontiguousarray(features, dtype="<f4")
        return [pa.FixedSizeBinaryArray.from_buffers(pa.binary(width), n,
                                                     [None, pa.py_buffer(data)])]
    flat = features.reshape(n, steps * n_features)
    return [pa.array(np.ascontiguousarray(flat[:, i])) for i in range(flat.shape[1])]


def _ordered_map(fn: Callable[[tuple[int, int]], _T], items: list[tuple[int, int]],
                 workers: int) -> Iterator[_T]:
    if workers <= 1 or len(items) <= 1:
        for item in items:
            yield fn(item)
        return
    with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
        pending: collections.deque[concurrent.futures.Future[_T]] = collections.deque()
        queue = iter(items)
        for item in queue:
            pending.append(pool.submit(fn, item))
            if len(pending) > workers:
                break
        while pending:
            result = pending.popleft().result()
            nxt = next(queue, None)
            if nxt is not None:
                pending.append(pool.submit(fn, nxt))
            yield result


def extract_windows(table: pa.Table, geometry: SiteGeometry, config: PreprocessConfig,
                    seed: int) -> RecordingWindows:
    """Label one recording's windows and assign the vehicle-disjoint split.

    ``table`` is a validated canonical trajectory table of one recording. Random choices (LK
    subsampling; the split) come from ``seed``, the site and the recording name
    (:func:`laneintent.split.rng_for`), so a recording's windows do not depend on which other
    recordings are processed, or in which order. The split takes ``test_fraction`` of the
    recording's vehicles that have windows, stratified by whether a vehicle has a lane-change
    window.
    """
    index = TrajectoryIndex(table, geometry, config.smoothing)
    labelled = label_windows(index, config, rng_for(seed, "lk_keep", index.site, index.recording))
    track = index.track_of_row[labelled.rows]
    tracks, inverse = np.unique(track, return_inverse=True)
    has_lc = np.zeros(len(tracks), dtype=bool)
    np.logical_or.at(has_lc, inverse, labelled.label_code != LK)
    rng = rng_for(seed, "split", index.site, index.recording)
    test_track = (split_vehicles(len(tracks), config.test_fraction, rng, strata=has_lc)
                  if len(tracks) else np.zeros(0, dtype=bool))
    return RecordingWindows(index, labelled, test_track[inverse], config)


# ---------------------------------------------------------------------------------------------
# Window files


class WindowWriter:
    """Streams window tables into one Parquet file, one row group per table.

    Statistics are kept for the identifier columns only (filters on ``split``/``label``/
    ``recording`` can skip row groups); the feature columns are written without dictionary.
    """

    def __init__(self, path: str | Path, steps: int, compression: str = "zstd",
                 layout: str = "binary") -> None:
        schema = window_schema(steps, layout)
        id_columns = schema.names[: schema.names.index(STATIC_NAMES[0])]
        self._writer = pq.ParquetWriter(
            path, schema,
            compression=compression,
            compression_level=1 if compression == "zstd" else None,
            use_dictionary=["site", "recording", "label", "split"],
            write_statistics=id_columns,
        )
        self.rows = 0

    def write(self, table: pa.Table) -> None:
        if table.num_rows:
            self._writer.write_table(table, row_group_size=table.num_rows)
            self.rows += table.num_rows

    def close(self) -> None:
        self._writer.close()

    def __enter__(self) -> WindowWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class WindowData:
    """A window file read back: identifiers, features ``(N, T, 36)``, static ``(N, 7)``."""

    meta: pa.Table
    """Every column before the features (ids, label, ttlc, split, lane, SV ids)."""
    features: np.ndarray
    static: np.ndarray

    @property
    def labels(self) -> np.ndarray:
        """Label codes ``(N,)`` int8 (0 LCL, 1 LK, 2 LCR)."""
        return self.meta.column("label_code").to_numpy()


def read_windows(path: str | Path, filters: list | None = None) -> WindowData:
    """Read a window file (either feature layout) into a :class:`WindowData`.

    Features come back as float32 ``(N, T, 36)``, static one-hot as float32 ``(N, 7)``.
    ``filters`` go to :func:`pyarrow.parquet.read_table`, e.g. ``[("split", "=", "train")]``.
    """
    try:
        table = pq.read_table(path, filters=filters)
    except FileNotFoundError:
        raise DataError("window file not found", path=path) from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise DataError(f"not a readable Parquet file: {exc}", path=path) from None
    metadata = table.schema.metadata or {}
    try:
        steps = int(metadata[b"laneintent.steps"])
        layout = metadata[b"laneintent.feature_layout"].decode()
        expected = window_schema(steps, layout)
    except (KeyError, ValueError):
        raise DataError("not a window table (no laneintent schema metadata)", path=path) from None
    if table.column_names != expected.names:
        bad = next((a for a, b in zip(table.column_names, expected.names, strict=False)
                    if a != b), None)
        raise DataError("columns differ from the window schema", path=path, column=bad)
    n = table.num_rows
    first_feature = expected.names.index(STATIC_NAMES[-1]) + 1
    if layout == "binary":
        features = np.empty((n, steps * N_FEATURES), dtype=np.float32)
        at = 0
        for chunk in table.column("features").chunks:
            if len(chunk) == 0:
                continue
            width = chunk.type.byte_width
            raw = np.frombuffer(chunk.buffers()[1], dtype=np.uint8,
                                count=(chunk.offset + len(chunk)) * width)
            values = raw[chunk.offset * width:].view("<f4").reshape(len(chunk), -1)
            features[at:at + len(chunk)] = values
            at += len(chunk)
    else:
        features = np.empty((n, steps * N_FEATURES), dtype=np.float32)
        block = 8192  # transpose in blocks that stay in cache
        names = expected.names[first_feature:]
        for lo in range(0, n, block):
            part = table.slice(lo, block).select(names)
            features[lo:lo + part.num_rows] = np.stack(
                [column.to_numpy() for column in part.columns], axis=1)
    static = np.zeros((n, N_STATIC), dtype=np.float32)
    for i, name in enumerate(STATIC_NAMES):
        static[:, i] = table.column(name).to_numpy()
    meta = table.select(expected.names[: expected.names.index(STATIC_NAMES[0])])
    return WindowData(meta=meta, features=features.reshape(n, steps, N_FEATURES), static=static)


def read_trajectories(path: str | Path, geometry: SiteGeometry) -> pa.Table:
    """Read and validate one canonical trajectory file of ``geometry``'s site.

    Any problem (unreadable file, schema violation, lane id unknown to the geometry, another
    site's data) is a one-line :class:`~laneintent.errors.DataError` naming the file.
    """
    try:
        table = pq.read_table(path)
    except FileNotFoundError:
        raise DataError("trajectory file not found", path=path) from None
    except (pa.ArrowInvalid, OSError) as exc:
        raise DataError(f"not a readable Parquet file: {exc}", path=path) from None
    table = validate_trajectories(table, path, geometry.lane_ids)
    site = table.column("site")[0].as_py()
    if site != geometry.site:
        raise DataError(f"site {site!r} in a {geometry.site!r} recording", path=path, row=0,
                        column="site")
    return table


class Progress(Protocol):
    """What :func:`preprocess_site` reports progress to (a ``tqdm`` bar fits)."""

    total: float | None

    def update(self, n: float = 1) -> bool | None: ...

    def refresh(self) -> None: ...


def preprocess_site(recordings: Sequence[str | Path], geometry: SiteGeometry,
                    config: PreprocessConfig, seed: int, out: str | Path,
                    progress: Progress | None = None) -> dict[str, dict[str, object]]:
    """Window one site: every recording file into one Parquet window file ``out``.

    Recordings are read, validated and labelled one ahead (in a background thread) while the
    current one's windows are built by ``config.workers`` threads in chunks of
    ``config.row_group_windows`` and streamed to ``out`` (one row group per chunk), so memory
    stays at about one recording's index plus ``workers + 1`` chunks. Returns the per-recording
    reports (:func:`label_windows`, plus split counts). The caller makes ``out`` atomic.
    """

    def prepare(path: str | Path) -> RecordingWindows:
        return extract_windows(read_trajectories(path, geometry), geometry, config, seed)

    reports: dict[str, dict[str, object]] = {}
    buffers = FeatureBuffers()
    with concurrent.futures.ThreadPoolExecutor(max_workers=1) as loader, \
            WindowWriter(out, config.steps, config.compression,
                         config.feature_layout) as writer:
        upcoming = [loader.submit(prepare, path) for path in recordings[:1]]
        for i in range(len(recordings)):
            current = upcoming.pop().result()
            if i + 1 < len(recordings):
                upcoming.append(loader.submit(prepare, recordings[i + 1]))
            if progress is not None:
                progress.total = (progress.total or 0) + len(current)
                progress.refresh()
            for table in current.tables(config.row_group_windows, config.workers, buffers):
                writer.write(table)
                if progress is not None:
                    progress.update(table.num_rows)
            reports[current.index.recording] = current.report
    return reports


__all__ = [
    "SKIP_REASONS",
    "FeatureBuffers",
    "LabelledRows",
    "Progress",
    "RecordingWindows",
    "TrajectoryIndex",
    "WindowData",
    "WindowWriter",
    "Windows",
    "build_rows",
    "build_windows",
    "buildable",
    "extract_windows",
    "label_windows",
    "preprocess_site",
    "read_trajectories",
    "read_windows",
]
