"""Feature rows of windows: target-vehicle, surrounding-vehicle and static features.

:func:`build_windows` turns arbitrary (vehicle, last frame) requests into feature arrays — what
``predict`` and the baselines use; :func:`build_rows` does the same for TV rows of a
:class:`~laneintent.data.windows.index.TrajectoryIndex` (the labelled extraction's path). Everything
is vectorised over windows: frame-indexed row arithmetic, never a per-window DataFrame filter.

Window
    A window is identified by its target vehicle (TV) and its last history frame ``t``. Its
    ``history_frames`` frames ``t - history_frames + 1 .. t`` are downsampled by ``downsample``
    keeping the last frame: time step ``k`` (0 = oldest) is frame
    ``t - (T - 1 - k) * downsample``, ``T = (history_frames - 1) // downsample + 1`` (20 with the
    defaults: frames ``t - 38, t - 36, ..., t``).

Target-vehicle features (per time step)
    ``y``: ``local_x`` minus its value at step 0 (so ``y[0] = 0``); ``d_y``, ``v_y``, ``v_x``:
    the row state of :class:`~laneintent.data.windows.index.TrajectoryIndex` (its module docstring).

Surrounding-vehicle features
    The SV set (:meth:`~laneintent.data.windows.index.TrajectoryIndex.select_svs`) is fixed for the
    whole window: an SV that entered the scene (or has a tracking gap) after the window start has
    no row at the earlier steps; those steps are filled by extrapolating backwards from its next
    observed step with constant relative velocity (``dx`` and ``dy`` move with ``dvx``/``dvy``,
    which are held). Vehicles that left the scene before ``t`` are not SVs.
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
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from laneintent.config import PreprocessConfig
from laneintent.data.schema import (
    FRAME_PERIOD_S,
    N_FEATURES,
    N_STATIC_FEATURES,
    SV_SLOTS,
)
from laneintent.data.windows.index import LAT, LON, N_SLOTS, VX, VY, TrajectoryIndex
from laneintent.errors import DataError

SYNTHETIC_ID = -1
"""``sv_<slot>`` value of a synthetic surrounding vehicle."""

_SLOT_SIDE = np.array([0 if s in ("preceding", "following") else
                       (-1 if s.startswith("left") else 1) for s in SV_SLOTS])
"""Per slot: 0 own lane, -1 left lane, +1 right lane."""
_SLOT_AHEAD = np.array([s.endswith("preceding") for s in SV_SLOTS])
_SLOT_BEHIND = np.array([s.endswith("following") for s in SV_SLOTS])


def _steps_back(config: PreprocessConfig) -> np.ndarray:
    """Frames between each time step and the last history frame, shape ``(T,)``, oldest first."""
    return np.arange(config.steps - 1, -1, -1, dtype=np.int64) * config.downsample


@dataclass(frozen=True)
class Windows:
    """Feature arrays of ``n`` windows."""

    rows: np.ndarray
    """TV row of each window, ``(n,)``."""
    features: np.ndarray
    """``(n, T, 36)`` float32, C-contiguous; features in
    :data:`~laneintent.data.schema.FEATURE_NAMES`
    order."""
    static: np.ndarray
    """``(n, 7)`` int8 one-hot, :data:`~laneintent.data.schema.STATIC_NAMES`."""
    sv_ids: np.ndarray
    """``(n, 8)`` vehicle id per :data:`~laneintent.data.schema.SV_SLOTS`; -1 synthetic."""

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

    static = np.zeros((n, N_STATIC_FEATURES), dtype=np.int8)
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



class FeatureBuffers:
    """A small free list of float32 ``(n, T, 36)`` feature buffers (see
    :meth:`laneintent.data.windows.extract.RecordingWindows.tables`)."""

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


__all__ = [
    "N_FEATURES",
    "SYNTHETIC_ID",
    "FeatureBuffers",
    "Windows",
    "build_rows",
    "build_windows",
    "buildable",
]
