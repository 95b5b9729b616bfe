"""Every vehicle's lateral motion on the road: |v_y| near and away from lane changes, its
autocorrelation and its jumps, with bootstrap intervals over the real vehicles
(``fidelity.json`` ``vehicle_lateral``; see :mod:`laneintent.evaluation.fidelity`).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping

import numpy as np

from laneintent.data.lanechanges import LEFT, LaneChangeEvents
from laneintent.data.schema import FRAME_PERIOD_S
from laneintent.evaluation.fidelity.lane_changes import _counted_rows, _rounded
from laneintent.evaluation.fidelity.windows import compare

NEAR_CHANGE_S = 2.0
"""A frame this close (s) to one of its vehicle's lane changes is *near* it."""
AUTOCORRELATION_LAGS_S = (0.1, 0.2, 0.3, 0.5, 1.0)
"""Lags (s) of the v_y autocorrelation in :func:`vehicle_lateral_motion`."""
JUMP_STEP_FRAMES = 2
JUMP_STEPS = 4
"""A frame's lateral *jump*: its v_y minus the mean v_y of the ``JUMP_STEPS`` frames
``JUMP_STEP_FRAMES``, ``2 * JUMP_STEP_FRAMES``, ... before it, what a window's last time step
shows against the 0.8 s before it with the default downsampling
(:func:`laneintent.experiments.window_slices.last_step_jump`)."""
JUMP_THRESHOLD_M_S = 0.5
"""A jump at least this large (m/s) counts in ``vehicle_lateral.jump_share``."""
BEFORE_CHANGE_S = 4.0
"""Frames up to this long (s) before one of its vehicle's crossings are *before* that change
(the TTLCs of lane-change windows): their jumps are counted toward and against its side."""


def vehicle_lateral_motion(vehicle: np.ndarray, frame: np.ndarray, local_x: np.ndarray,
                           lane_id: np.ndarray, local_y: np.ndarray,
                           interim_lanes: frozenset[int] | set[int], events: LaneChangeEvents,
                           local_y_span: tuple[float, float] | None = None
                           ) -> dict[str, np.ndarray]:
    """|v_y| (m/s) of every frame ``(N,)`` on a counted lane (not ``interim_lanes``; inside
    ``local_y_span`` when given), split into ``"away"`` and ``"near"`` (within
    :data:`NEAR_CHANGE_S` of one of the vehicle's ``events``), and ``"lag_sums"``, shape
    ``(V, L, 6)``: per vehicle with away frames and lag of :data:`AUTOCORRELATION_LAGS_S`, the
    sums ``(n, Σa, Σb, Σa², Σb², Σab)`` over its pairs of away frames ``a = v_y(f)``,
    ``b = v_y(f + lag)`` (:func:`pooled_autocorrelation`; vehicles are the bootstrap's unit).
    ``"jump_away"`` and ``"jump_near"``: the |jump| (:data:`JUMP_STEPS`) of every counted frame
    whose track has the earlier frames it needs, and ``"jump_counts"`` ``(V, 7)``: per vehicle
    with such frames, its away frames, those with |jump| >= :data:`JUMP_THRESHOLD_M_S`, its
    near frames and those with a jump that large, its frames within :data:`BEFORE_CHANGE_S`
    before a crossing, and those whose jump reaches the threshold toward the new lane and
    against it.

    Rows sorted by (vehicle, frame); ``v_y`` is the backward difference of ``local_x`` over the
    frame step, as ``preprocess`` computes it; a track's first row has none and is left out
    (``preprocess`` repeats the second row's value there).
    """
    vehicle, frame = np.asarray(vehicle), np.asarray(frame, dtype=np.int64)
    local_x = np.asarray(local_x, dtype=np.float64)
    n = len(vehicle)
    same_track = np.zeros(n, dtype=bool)
    same_track[1:] = vehicle[1:] == vehicle[:-1]
    v_y = np.full(n, np.nan)
    step = np.maximum(np.diff(frame), 1) * FRAME_PERIOD_S
    v_y[1:] = np.where(same_track[1:], np.diff(local_x) / step, np.nan)
    # Near: the vehicle's closest event frame at most NEAR_CHANGE_S away. One key per (vehicle,
    # frame) on a line where different vehicles lie further apart than any window.
    vehicle_index = np.cumsum(~same_track)  # rows come sorted by vehicle
    reach = round(NEAR_CHANGE_S / FRAME_PERIOD_S)
    lead = round(BEFORE_CHANGE_S / FRAME_PERIOD_S)
    margin = max(reach, lead, JUMP_STEPS * JUMP_STEP_FRAMES)
    spacing = int(frame.max() - frame.min()) + 2 * margin + 1 if n else 1
    key = vehicle_index.astype(np.int64) * spacing + (frame - (frame.min() if n else 0))
    near = np.zeros(n, dtype=bool)
    side = np.zeros(n)  # +1 / -1: right / left, the side of a change at most `lead` frames on
    if len(events.row):
        unsorted_key = key[np.asarray(events.row)]
        order = np.argsort(unsorted_key)
        event_key = unsorted_key[order]
        at = np.searchsorted(event_key, key)
        for neighbour in (np.clip(at - 1, 0, None), np.clip(at, None, len(event_key) - 1)):
            near |= np.abs(event_key[neighbour] - key) <= reach
        following = np.minimum(np.searchsorted(event_key, key, side="right"),
                               len(event_key) - 1)
        ahead = event_key[following] - key
        event_side = np.where(np.asarray(events.direction)[order] == LEFT, -1.0, 1.0)
        side = np.where((ahead > 0) & (ahead <= lead), event_side[following], 0.0)
    keep = ~np.isnan(v_y) & _counted_rows(lane_id, local_y, interim_lanes, local_y_span)
    away = keep & ~near
    signed_jump = _jumps(v_y, key)
    jump = np.abs(signed_jump)
    has_jump = keep & ~np.isnan(jump)
    return {"away": np.abs(v_y[away]), "near": np.abs(v_y[keep & near]),
            "lag_sums": _lag_sums(v_y, frame, vehicle_index, away),
            "jump_away": jump[has_jump & ~near], "jump_near": jump[has_jump & near],
            "jump_counts": _jump_counts(signed_jump, vehicle_index, has_jump, near, side)}


def _jumps(v_y: np.ndarray, key: np.ndarray) -> np.ndarray:
    """``(N,)`` each row's jump (:data:`JUMP_STEPS`), NaN where its track lacks a row (or a
    v_y) at one of the earlier frames; ``key``: sorted, frame-spaced keys of one vehicle."""
    before = np.zeros(len(v_y))
    for step in range(1, JUMP_STEPS + 1):
        wanted = key - step * JUMP_STEP_FRAMES
        at = np.clip(np.searchsorted(key, wanted), 0, max(len(key) - 1, 0))
        before += np.where(key[at] == wanted, v_y[at], np.nan) if len(key) else 0.0
    return v_y - before / JUMP_STEPS


def _jump_counts(signed_jump: np.ndarray, vehicle_index: np.ndarray, has_jump: np.ndarray,
                 near: np.ndarray, side: np.ndarray) -> np.ndarray:
    """The ``"jump_counts"`` of :func:`vehicle_lateral_motion`, ``(V, 7)``; ``side``: per row
    the side (+1 right, -1 left, 0 none) of the change it is before."""
    n_vehicles = int(vehicle_index[-1]) if len(signed_jump) else 0
    owner = vehicle_index - 1
    jump = np.nan_to_num(signed_jump)
    large = has_jump & (np.abs(jump) >= JUMP_THRESHOLD_M_S)
    before = has_jump & (side != 0)
    toward = jump * side
    counts = np.stack([np.bincount(owner[mask], minlength=n_vehicles)
                       for mask in (has_jump & ~near, large & ~near, has_jump & near,
                                    large & near, before,
                                    before & (toward >= JUMP_THRESHOLD_M_S),
                                    before & (toward <= -JUMP_THRESHOLD_M_S))], axis=1)
    return counts[counts[:, [0, 2, 4]].sum(axis=1) > 0].astype(np.int64)


def _lag_sums(v_y: np.ndarray, frame: np.ndarray, vehicle_index: np.ndarray,
              away: np.ndarray, lags_s: tuple[float, ...] = AUTOCORRELATION_LAGS_S
              ) -> np.ndarray:
    """The ``"lag_sums"`` of :func:`vehicle_lateral_motion`, ``(V, L, 6)``, at ``lags_s``."""
    n = len(v_y)
    n_vehicles = int(vehicle_index[-1]) if n else 0
    sums = np.zeros((n_vehicles, len(lags_s), 6))
    for column, lag_s in enumerate(lags_s):
        lag = round(lag_s / FRAME_PERIOD_S)
        if n <= lag:
            continue
        # Row i and row i + lag: the same vehicle exactly lag frames later, both away.
        pair = (away[:-lag] & away[lag:] & (vehicle_index[:-lag] == vehicle_index[lag:])
                & (frame[lag:] - frame[:-lag] == lag))
        a, b = v_y[:-lag][pair], v_y[lag:][pair]
        owner = vehicle_index[:-lag][pair] - 1
        for moment, values in enumerate((np.ones_like(a), a, b, a * a, b * b, a * b)):
            sums[:, column, moment] = np.bincount(owner, weights=values, minlength=n_vehicles)
    return sums[sums[:, :, 0].sum(axis=1) > 0]


def pooled_autocorrelation(lag_sums: np.ndarray) -> np.ndarray:
    """Pearson correlation per lag, shape ``(L,)``, of the pairs behind ``lag_sums``
    ``(V, L, 6)`` (:func:`vehicle_lateral_motion`) pooled over vehicles (or ``(..., V, L, 6)``
    summed over the vehicle axis); NaN where a lag has fewer than two pairs or one side of
    its pairs is constant."""
    n, sa, sb, saa, sbb, sab = np.moveaxis(np.asarray(lag_sums).sum(axis=-3), -1, 0)
    spread_a, spread_b = n * saa - sa**2, n * sbb - sb**2
    # A constant side (spread zero up to rounding) has no correlation.
    defined = (n >= 2) & (spread_a > 1e-9 * n * saa) & (spread_b > 1e-9 * n * sbb)
    with np.errstate(invalid="ignore", divide="ignore"):
        r = (n * sab - sa * sb) / np.sqrt(spread_a * spread_b)
    return np.where(defined, r, np.nan)


def compare_lateral_motion(simulated: Mapping[str, np.ndarray], real: Mapping[str, np.ndarray],
                           *, resamples: int = 1000, level: float = 0.95, seed: int = 0
                           ) -> dict[str, object]:
    """Simulated against real :func:`vehicle_lateral_motion`: both |v_y| splits compared, each
    side's share of vehicle-time near a change, and the v_y autocorrelation away from changes
    per lag with the real one's percentile bootstrap interval (``resamples`` resamples of the
    real vehicles at ``level``), and the lateral jumps: their |jump| away from and near changes
    compared, and the share of frames with a jump of at least :data:`JUMP_THRESHOLD_M_S` away
    and near, with the real shares' bootstrap interval over the same resampled vehicles."""
    def share(motion: Mapping[str, np.ndarray]) -> float | None:
        frames = len(motion["away"]) + len(motion["near"])
        return round(len(motion["near"]) / frames, 4) if frames else None

    names = {"away": "abs_v_y_away_from_changes", "near": "abs_v_y_near_changes",
             "jump_away": "abs_jump_away_from_changes", "jump_near": "abs_jump_near_changes"}
    real_sums, real_counts = np.asarray(real["lag_sums"]), np.asarray(real["jump_counts"])
    rng = np.random.default_rng(seed)
    low, high = _vehicle_bootstrap(pooled_autocorrelation, real_sums,
                                   len(AUTOCORRELATION_LAGS_S), resamples, level, rng)
    jump_low, jump_high = _vehicle_bootstrap(_jump_shares, real_counts, len(JUMP_SHARES),
                                             resamples, level, rng)
    return {
        "near_change_s": NEAR_CHANGE_S,
        "time_share_near_changes": {"simulated": share(simulated), "real": share(real)},
        "measures": compare({names[k]: simulated[k] for k in names},
                            {names[k]: real[k] for k in names}),
        "jump_share": {
            "threshold_m_s": JUMP_THRESHOLD_M_S,
            "before_change_s": BEFORE_CHANGE_S,
            **{name: dict(zip(JUMP_SHARES, _rounded(values), strict=True)) for name, values in (
                ("simulated", _jump_shares(np.asarray(simulated["jump_counts"]))),
                ("real", _jump_shares(real_counts)),
                ("real_ci_low", jump_low), ("real_ci_high", jump_high))},
        },
        "v_y_autocorrelation_away": {
            "lag_s": list(AUTOCORRELATION_LAGS_S),
            "simulated": _rounded(pooled_autocorrelation(simulated["lag_sums"])),
            "real": _rounded(pooled_autocorrelation(real_sums)),
            "real_ci_low": _rounded(low), "real_ci_high": _rounded(high),
            "bootstrap_level": level,
            "n_vehicles": {"simulated": int(len(simulated["lag_sums"])),
                           "real": int(len(real_sums))},
        },
    }


def _vehicle_bootstrap(statistic: Callable[[np.ndarray], np.ndarray], per_vehicle: np.ndarray,
                       size: int, resamples: int, level: float, rng: np.random.Generator
                       ) -> tuple[np.ndarray, np.ndarray]:
    """Percentile interval ``(low, high)``, each ``(size,)``, of ``statistic`` over
    ``resamples`` resamples of the vehicles (rows of ``per_vehicle``, ``(V, ...)``, passed as
    ``(resamples, V, ...)``); NaN without vehicles, NaN draws left out."""
    if not len(per_vehicle):
        return np.full(size, np.nan), np.full(size, np.nan)
    draws = rng.integers(0, len(per_vehicle), size=(resamples, len(per_vehicle)))
    tail = (1.0 - level) / 2.0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = np.nanquantile(statistic(per_vehicle[draws]), [tail, 1.0 - tail], axis=0)
    return low, high


JUMP_SHARES = ("away", "near", "before_change_toward", "before_change_against")
"""The shares of ``vehicle_lateral.jump_share``, in :func:`_jump_shares` order."""


def _jump_shares(counts: np.ndarray) -> np.ndarray:
    """``(..., 4)`` shares of frames with a large jump (:data:`JUMP_SHARES`: away, near, and
    before a crossing toward and against the new lane) of ``counts`` ``(..., V, 7)``
    (:func:`vehicle_lateral_motion`'s ``"jump_counts"``) summed over vehicles; NaN without
    frames."""
    totals = np.asarray(counts, dtype=np.float64).sum(axis=-2)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.stack([totals[..., 1] / totals[..., 0], totals[..., 3] / totals[..., 2],
                         totals[..., 5] / totals[..., 4], totals[..., 6] / totals[..., 4]],
                        axis=-1)


