"""Lateral tracking noise of a trajectory table: how much a lane keeper's differentiated
lateral position moves, and how fast that motion forgets itself.

Computed the same way on any canonical trajectory table (raw NGSIM rows, the CommonRoad-derived
sample, the sample with added noise, a simulation), so that a noise model can be fitted to raw
rows (``studies/raw_noise_fit.py``) and the ``transfer`` stage's noisy variants be checked
against them. A *lane keeper's frame* is one whose vehicle stays on the same lane for
:data:`LANE_KEEPING_S` either side (as far as its track reaches); its ``v_y`` is the backward
difference of ``local_x`` over the frame step, as ``preprocess`` computes it.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from laneintent.data.schema import FRAME_PERIOD_S
from laneintent.evaluation.fidelity.lateral import _lag_sums, pooled_autocorrelation

LANE_KEEPING_S = 4.0
"""A frame counts as lane keeping when its vehicle's lane is the same this long (s) before and
after it (or up to its track's end, when that comes first)."""
NOISE_LAGS_S = (0.1, 0.2, 0.3, 0.5, 1.0)
"""Lags (s) of the lane keepers' v_y autocorrelation in :func:`lateral_noise`."""
NOISE_QUANTILES = (0.5, 0.9, 0.99)
"""Quantiles of the lane keepers' |v_y| in :func:`lateral_noise`."""


def lane_keeping_frames(vehicle: np.ndarray, frame: np.ndarray, lane_id: np.ndarray,
                        keep_s: float = LANE_KEEPING_S) -> np.ndarray:
    """``(N,)`` bool: rows whose vehicle has no row on another lane within ``keep_s`` (in
    frames) before or after them. Rows sorted by (vehicle, frame)."""
    vehicle, frame = np.asarray(vehicle), np.asarray(frame, dtype=np.int64)
    lane_id = np.asarray(lane_id)
    n = len(vehicle)
    if n == 0:
        return np.zeros(0, dtype=bool)
    reach = round(keep_s / FRAME_PERIOD_S)
    new_track = np.r_[True, vehicle[1:] != vehicle[:-1]]
    new_run = new_track | np.r_[True, lane_id[1:] != lane_id[:-1]]
    run = np.cumsum(new_run) - 1
    starts = np.flatnonzero(new_run)
    ends = np.r_[starts[1:], n] - 1
    # The nearest frame on another lane: the previous run's last frame and the next run's
    # first, when those runs belong to the same vehicle.
    first_of_track = new_track[starts]
    last_of_track = np.r_[first_of_track[1:], True]
    before = np.where(first_of_track, np.iinfo(np.int64).min // 2,
                      frame[np.maximum(starts - 1, 0)])
    after = np.where(last_of_track, np.iinfo(np.int64).max // 2,
                     frame[np.minimum(ends + 1, n - 1)])
    return (frame - before[run] > reach) & (after[run] - frame > reach)


def lateral_noise(vehicle: np.ndarray, frame: np.ndarray, local_x: np.ndarray,
                  lane_id: np.ndarray, *, keep_s: float = LANE_KEEPING_S,
                  lags_s: tuple[float, ...] = NOISE_LAGS_S) -> dict[str, object]:
    """Lane keepers' |v_y| quantiles (:data:`NOISE_QUANTILES`) and the Pearson autocorrelation
    of their v_y at ``lags_s``, pooled over vehicles (pairs of lane-keeping frames of one
    vehicle exactly a lag apart).

    Rows sorted by (vehicle, frame); a track's first row has no v_y and is left out.

    Returns
    -------
    dict
        ``n_frames`` (lane-keeping frames with a v_y), ``n_vehicles``, ``abs_v_y``
        (``{"p50", "p90", "p99"}``, m/s, None without frames), ``lag_s`` and
        ``autocorrelation`` (one value per lag, None where undefined).
    """
    vehicle, frame = np.asarray(vehicle), np.asarray(frame, dtype=np.int64)
    local_x = np.asarray(local_x, dtype=np.float64)
    n = len(vehicle)
    same_track = np.r_[False, vehicle[1:] == vehicle[:-1]] if n else np.zeros(0, bool)
    v_y = np.full(n, np.nan)
    if n > 1:
        step = np.maximum(np.diff(frame), 1) * FRAME_PERIOD_S
        v_y[1:] = np.where(same_track[1:], np.diff(local_x) / step, np.nan)
    keep = lane_keeping_frames(vehicle, frame, lane_id, keep_s) & ~np.isnan(v_y)
    values = np.abs(v_y[keep])
    quantiles = ({f"p{round(100 * q)}": None for q in NOISE_QUANTILES} if not len(values) else
                 {f"p{round(100 * q)}": round(float(np.quantile(values, q)), 4)
                  for q in NOISE_QUANTILES})
    vehicle_index = np.cumsum(~same_track)
    sums = _lag_sums(v_y, frame, vehicle_index, keep, tuple(lags_s))
    r = pooled_autocorrelation(sums) if len(sums) else np.full(len(lags_s), np.nan)
    return {
        "n_frames": int(keep.sum()),
        "n_vehicles": int(len(np.unique(vehicle[keep]))),
        "abs_v_y": quantiles,
        "lag_s": list(lags_s),
        "autocorrelation": [None if np.isnan(value) else round(float(value), 4)
                            for value in r],
    }


def longitudinal_noise(vehicle: np.ndarray, frame: np.ndarray, local_y: np.ndarray,
                       lane_id: np.ndarray, *, keep_s: float = LANE_KEEPING_S
                       ) -> dict[str, object]:
    """Lane keepers' |a_x| quantiles (:data:`NOISE_QUANTILES`, m/s²): the second backward
    difference of ``local_y`` over consecutive frames of one track.

    ``v_x`` itself carries the vehicle's speed, so its quantiles say nothing of the tracking
    noise; its frame-to-frame change does (0.1 m of white jitter alone gives ~25 m/s² at
    10 Hz). Rows sorted by (vehicle, frame).

    Returns
    -------
    dict
        ``n_frames`` and ``abs_a_x`` (``{"p50", "p90", "p99"}``, None without frames).
    """
    vehicle, frame = np.asarray(vehicle), np.asarray(frame, dtype=np.int64)
    local_y = np.asarray(local_y, dtype=np.float64)
    n = len(vehicle)
    a_x = np.full(n, np.nan)
    if n > 2:
        # Both steps within one track and one frame apart: a gap is no acceleration.
        steady = ((vehicle[2:] == vehicle[1:-1]) & (vehicle[1:-1] == vehicle[:-2])
                  & (frame[2:] - frame[1:-1] == 1) & (frame[1:-1] - frame[:-2] == 1))
        second = local_y[2:] - 2 * local_y[1:-1] + local_y[:-2]
        a_x[2:] = np.where(steady, second / FRAME_PERIOD_S**2, np.nan)
    keep = lane_keeping_frames(vehicle, frame, lane_id, keep_s) & ~np.isnan(a_x)
    values = np.abs(a_x[keep])
    return {"n_frames": int(keep.sum()),
            "abs_a_x": {f"p{round(100 * q)}": (round(float(np.quantile(values, q)), 4)
                                                if len(values) else None)
                        for q in NOISE_QUANTILES}}


def table_lateral_noise(table: pa.Table, *, keep_s: float = LANE_KEEPING_S,
                        lags_s: tuple[float, ...] = NOISE_LAGS_S) -> dict[str, object]:
    """:func:`lateral_noise` of one canonical trajectory table (sorted by vehicle, frame)."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "local_x",
                                                           "lane_id"))
    return lateral_noise(*columns, keep_s=keep_s, lags_s=lags_s)


def table_longitudinal_noise(table: pa.Table, *, keep_s: float = LANE_KEEPING_S
                             ) -> dict[str, object]:
    """:func:`longitudinal_noise` of one canonical trajectory table."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "local_y",
                                                           "lane_id"))
    return longitudinal_noise(*columns, keep_s=keep_s)
