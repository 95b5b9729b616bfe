"""Simulation fidelity: the distributions the classifier reads, simulated against real.

Every measure is taken from the windows themselves (the last history step of each window,
or the whole window for displacements), with the same features the autoencoder sees, so a gap
here is a gap in what the model learns from:

``lk_abs_v_y``
    Lane keepers' |v_y| (m/s): tracking noise and lateral wander.
``lk_abs_lateral_displacement``
    Lane keepers' |y| at the last step: lateral travel over the 4 s window (m).
``lk_abs_lane_offset``
    Lane keepers' |d_y|: distance from the lane centre in half lane widths.
``lc_<side>_abs_v_y_ttlc_<a>_<b>``, ``lc_<side>_abs_lateral_displacement_ttlc_<a>_<b>``
    The same for lane changes to the ``left`` / ``right`` with TTLC in ``(a, b]`` seconds: the
    lateral profile of a change as the crossing approaches.
``speed``
    v_x of every window (m/s): congestion.
``space_headway``
    Δx to a real preceding vehicle (m; synthetic ones excluded).
``lane_changes_per_vehicle``
    From the trajectory tables: events per vehicle (a single number per side).
``neighbour_lateral`` (:func:`neighbour_measures`)
    ``<own|left|right>_lane_abs_dvy_lk``: |dvy| of the surrounding vehicles of lane-keeping
    windows at the last step, by the lane the neighbour is in, real neighbours only (the
    synthetic ones stand still relative to the TV). What the TV reads of the traffic beside
    it moving sideways; neighbours mid-change fill the upper tail.
``vehicle_lateral`` (:func:`vehicle_lateral_motion`)
    Every vehicle's |v_y| at every frame of the real sample's stretch (not only the windows'
    TVs), away from and within :data:`NEAR_CHANGE_S` of one of its lane changes, and the share
    of vehicle-time near a change: what the neighbour measures mix, taken apart. Also the
    autocorrelation of v_y away from changes at :data:`AUTOCORRELATION_LAGS_S`, pooled over
    frame pairs of one vehicle, with a bootstrap interval over the real vehicles: how fast the
    lateral velocity the classifier reads forgets itself (a smooth tracking error keeps it
    correlated for a second, the real track's glitches do not). And its *jumps* (v_y against
    the 0.8 s before, :data:`JUMP_STEPS`) away from and near changes, with the share of frames
    whose jump reaches :data:`JUMP_THRESHOLD_M_S`: whether a sudden lateral step goes with
    lane changes (as on the real road) or with every frame alike; and in the
    :data:`BEFORE_CHANGE_S` before a crossing, the shares of frames jumping that much toward
    the new lane and back toward the old one: a step of the change itself, or symmetric
    tracking error.
``lane_change_direction``
    Per site, left and right lane-change events and left changes per right change: simulated,
    the real sample (US-101 only) and the paper-derived target
    (:data:`laneintent.evaluation.paper.LANE_CHANGE_EVENTS`). The classifier's LCR recall
    depends on it: a simulation short of right changes trains a model that rarely says LCR.
``lane_change_profile``
    Per side, the median |v_y| of lane changes at fixed times before and after the crossing
    (:data:`PROFILE_OFFSETS_S`), one value per *event* from its own track
    (:func:`lane_change_profiles`), with a bootstrap interval over the real events
    (:func:`compare_profiles`). The window measures above need 4 s of history before each
    TTLC, which the real sample's short excerpts seldom give (2-12 windows per bin); every
    event observed at an offset counts here, so this is the measure of a change's lateral
    shape. Windows see the offsets <= 0.
``lane_change_moves``
    Where on the road the changes happen: events counted by move (from lane > to lane), the
    total variation distance between the simulated and real move shares, and the share of
    events that enter or leave a *partial* lane (a lane that runs along only part of the
    section, e.g. US-101's auxiliary lane) with the real share's exact binomial interval
    (:func:`lane_change_moves`, :func:`compare_moves`). The simulated events are counted
    where the real sample was recorded (its ``local_y`` span) and over the whole section.
    With the vehicle-hours each side was observed on counted lanes
    (:func:`observed_vehicle_hours`), also how often changes happen: events per vehicle-hour,
    with the real rate's exact Poisson interval (:func:`poisson_rate_interval`), all events
    and those outside the partial lanes. Unlike ``lane_changes_per_vehicle`` this does not
    depend on how long each vehicle is watched: the real excerpts see a vehicle for ~6 s, the
    simulated section for ~20-45 s.

:func:`compare` gives both sides' quantiles, the ratio of medians and 90th percentiles, the
Wasserstein-1 distance (in the measure's unit) and the two-sample Kolmogorov-Smirnov statistic.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import scipy.stats
from scipy.stats import ks_2samp, wasserstein_distance

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.lanechanges import LEFT, RIGHT, LaneChangeEvents, find_lane_changes
from laneintent.data.schema import FEATURE_NAMES, FRAME_PERIOD_S
from laneintent.data.sites import SiteGeometry
from laneintent.data.windows.io import WindowSet

TTLC_BINS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0))
"""TTLC bins of the lane-change measures, ``(a, b]``."""
QUANTILES = (0.1, 0.5, 0.9)
PROFILE_OFFSETS_S = (-4.0, -3.5, -3.0, -2.5, -2.0, -1.5, -1.0, -0.5, 0.0, 0.5, 1.0)
"""Times from the crossing (s; 0: first frame in the new lane) of :func:`lane_change_profiles`."""
PROFILE_SIDES = ("left", "right", "both")

_Y = FEATURE_NAMES.index("y")
_D_Y = FEATURE_NAMES.index("d_y")
_V_Y = FEATURE_NAMES.index("v_y")
_V_X = FEATURE_NAMES.index("v_x")
_PRECEDING_DX = FEATURE_NAMES.index("preceding_dx")


NEIGHBOUR_LANES = {
    "own_lane": ("preceding", "following"),
    "left_lane": ("left", "left_preceding", "left_following"),
    "right_lane": ("right", "right_preceding", "right_following"),
}
"""The surrounding-vehicle slots of each lane, for :func:`neighbour_measures`."""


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


def bin_name(low: float, high: float) -> str:
    return f"ttlc_{low:g}_{high:g}"


def window_measures(windows: WindowSet, synthetic_ahead_m: float) -> dict[str, np.ndarray]:
    """The fidelity measures of a set of windows (module docstring), one array each."""
    last = windows.sequences[:, -1, :]
    labels = windows.labels
    lk = labels == LK
    measures = {
        "lk_abs_v_y": np.abs(last[lk, _V_Y]),
        "lk_abs_lateral_displacement": np.abs(last[lk, _Y]),
        "lk_abs_lane_offset": np.abs(last[lk, _D_Y]),
    }
    ttlc = np.round(windows.ttlc, 6)
    for code, side in ((LCL, "left"), (LCR, "right")):
        for low, high in TTLC_BINS_S:
            chosen = (labels == code) & (ttlc > low) & (ttlc <= high)
            name = bin_name(low, high)
            measures[f"lc_{side}_abs_v_y_{name}"] = np.abs(last[chosen, _V_Y])
            measures[f"lc_{side}_abs_lateral_displacement_{name}"] = np.abs(last[chosen, _Y])
    measures["speed"] = last[:, _V_X].astype(np.float64)
    dx = last[:, _PRECEDING_DX]
    measures["space_headway"] = dx[~np.isclose(dx, synthetic_ahead_m)].astype(np.float64)
    return {name: np.asarray(values, dtype=np.float64) for name, values in measures.items()}


def neighbour_measures(windows: WindowSet) -> dict[str, np.ndarray]:
    """``<lane>_abs_dvy_lk`` (module docstring), one array each: the last step's |dvy| of
    every real surrounding vehicle of the LK windows in the :data:`NEIGHBOUR_LANES` slots.

    A slot is synthetic when its ``dvx`` and ``dvy`` are 0 at every step (a vehicle moving
    with the TV: :mod:`laneintent.data.windows.features`); a real one never is.
    """
    # One feature's (N, T) strided view at a time, then the LK rows: never a copy of all 36.
    lk = windows.labels == LK
    measures = {}
    for lane, slots in NEIGHBOUR_LANES.items():
        values = []
        for slot in slots:
            dvx = windows.sequences[:, :, FEATURE_NAMES.index(f"{slot}_dvx")][lk]
            dvy = windows.sequences[:, :, FEATURE_NAMES.index(f"{slot}_dvy")][lk]
            real = ~((dvx == 0).all(axis=1) & (dvy == 0).all(axis=1))
            values.append(np.abs(dvy[real, -1]))
        measures[f"{lane}_abs_dvy_lk"] = np.concatenate(values).astype(np.float64)
    return measures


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
              away: np.ndarray) -> np.ndarray:
    """The ``"lag_sums"`` of :func:`vehicle_lateral_motion`, ``(V, L, 6)``."""
    n = len(v_y)
    n_vehicles = int(vehicle_index[-1]) if n else 0
    sums = np.zeros((n_vehicles, len(AUTOCORRELATION_LAGS_S), 6))
    for column, lag_s in enumerate(AUTOCORRELATION_LAGS_S):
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


def _quantiles(values: np.ndarray) -> dict[str, float | None]:
    if len(values) == 0:
        return {f"p{round(q * 100)}": None for q in QUANTILES}
    return {f"p{round(q * 100)}": round(float(v), 4)
            for q, v in zip(QUANTILES, np.quantile(values, QUANTILES), strict=True)}


def _ratio(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None or b == 0 else round(a / b, 3)


def compare(simulated: Mapping[str, np.ndarray], real: Mapping[str, np.ndarray]
            ) -> dict[str, dict[str, object]]:
    """Side-by-side summary of every measure present in both mappings.

    ``ratio_p50`` / ``ratio_p90`` are simulated / real; distances are ``None`` when a side has
    no values.
    """
    result = {}
    for name in simulated:
        if name not in real:
            continue
        sim, ref = np.asarray(simulated[name]), np.asarray(real[name])
        q_sim, q_real = _quantiles(sim), _quantiles(ref)
        both = len(sim) > 0 and len(ref) > 0
        result[name] = {
            "n_simulated": int(len(sim)),
            "n_real": int(len(ref)),
            "simulated": q_sim,
            "real": q_real,
            "ratio_p50": _ratio(q_sim["p50"], q_real["p50"]),
            "ratio_p90": _ratio(q_sim["p90"], q_real["p90"]),
            "wasserstein": round(float(wasserstein_distance(sim, ref)), 4) if both else None,
            "ks": round(float(ks_2samp(sim, ref).statistic), 4) if both else None,
        }
    return result


def noise_shift(simulated: np.ndarray, variants: Mapping[str, np.ndarray]
                ) -> dict[str, dict[str, float | None]]:
    """One measure (e.g. lane keepers' |v_y|) of the simulated training data and of named
    variants of the real sample (as recorded, with added tracking noise, ...): quantiles of
    each, and each variant's KS statistic against the simulated data (how far from what the
    model learnt). Keys: ``simulated``, then ``variants``' names in their order."""
    summary: dict[str, dict[str, float | None]] = {"simulated": dict(_quantiles(
        np.asarray(simulated, dtype=np.float64)))}
    for name, values in variants.items():
        values = np.asarray(values, dtype=np.float64)
        entry: dict[str, float | None] = dict(_quantiles(values))
        both = len(values) > 0 and len(simulated) > 0
        entry["ks_to_simulated"] = (round(float(ks_2samp(values, simulated).statistic), 4)
                                    if both else None)
        summary[name] = entry
    return summary


def _events(left: int, right: int) -> dict[str, object]:
    return {"left": int(left), "right": int(right),
            "left_per_right": round(left / right, 3) if right else None}


def direction_balance(simulated: Mapping[str, tuple[int, int]],
                      real: Mapping[str, tuple[int, int]],
                      targets: Mapping[str, Mapping[str, int]]) -> dict[str, dict[str, object]]:
    """Left/right lane-change events per simulated site: ``simulated``, ``real`` (sites the
    real sample covers) and ``target``, each ``{"left", "right", "left_per_right"}``
    (``None`` without right changes).

    ``simulated`` and ``real`` map a site to ``(left events, right events)``; ``targets`` a
    site to ``{"left": n, "right": n}`` (sites without a target get none).
    """
    balance: dict[str, dict[str, object]] = {}
    for site in sorted(simulated):
        entry = {"simulated": _events(*simulated[site])}
        if site in real:
            entry["real"] = _events(*real[site])
        if site in targets:
            entry["target"] = _events(targets[site]["left"], targets[site]["right"])
        balance[site] = entry
    return balance


def lane_change_profiles(vehicle: np.ndarray, frame: np.ndarray, local_x: np.ndarray,
                         lane_id: np.ndarray, interim_lanes: frozenset[int] | set[int],
                         min_dwell_frames: int,
                         offsets_s: Sequence[float] = PROFILE_OFFSETS_S, *,
                         events: LaneChangeEvents | None = None) -> dict[str, np.ndarray]:
    """|v_y| of every lane change at fixed times from its crossing, per side.

    Rows of shape ``(N,)`` sorted by (vehicle, frame), as canonical tables are; events as
    ``preprocess`` finds them (:func:`laneintent.data.lanechanges.find_lane_changes`). ``v_y``
    is the lateral velocity ``preprocess`` gives the classifier without smoothing: the backward
    difference ``(x[i] - x[i-1]) / 0.1 s`` between the vehicle's rows at frames ``f`` and
    ``f - 1``. Returns
    ``{"left": (n_left, K), "right": (n_right, K)}`` for the ``K`` offsets, NaN where the track
    has no row at that offset or none in the frame before it. ``events``: the rows' lane
    changes when already found (they are not looked for again).
    """
    vehicle, frame = np.asarray(vehicle), np.asarray(frame).astype(np.int64)
    local_x = np.asarray(local_x, dtype=np.float64)
    if events is None:
        events = find_lane_changes(vehicle, frame, lane_id, interim_lanes, min_dwell_frames)
    steps = np.rint(np.asarray(offsets_s) / FRAME_PERIOD_S).astype(np.int64)
    speed = np.full((len(events), len(steps)), np.nan)
    if len(events) == 0:
        return {"left": speed, "right": speed}
    # Rows are found by (vehicle, frame), so tracks with missing frames are read right.
    span = int(frame.max()) - int(frame.min()) + 2 + 2 * int(np.abs(steps).max())
    base = int(frame.min()) - int(np.abs(steps).max()) - 1
    key = vehicle.astype(np.int64) * span + (frame - base)
    event_key = events.vehicle_id.astype(np.int64) * span + (events.frame - base)

    def row_of(wanted: np.ndarray) -> np.ndarray:
        at = np.clip(np.searchsorted(key, wanted), 0, len(key) - 1)
        return np.where(key[at] == wanted, at, -1)

    for column, step in enumerate(steps):
        at, before = row_of(event_key + step), row_of(event_key + step - 1)
        observed = (at >= 0) & (before >= 0)
        velocity = np.abs(local_x[at] - local_x[before]) / FRAME_PERIOD_S
        speed[:, column] = np.where(observed, velocity, np.nan)
    return {"left": speed[events.direction == LEFT], "right": speed[events.direction == RIGHT]}


def _nanmedian(values: np.ndarray, axis: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN columns stay NaN
        return np.nanmedian(values, axis=axis)


def _rounded(values: np.ndarray) -> list[float | None]:
    return [None if np.isnan(v) else round(float(v), 4) for v in values]


def compare_profiles(simulated: Mapping[str, np.ndarray], real: Mapping[str, np.ndarray], *,
                     resamples: int, level: float, seed: int,
                     offsets_s: Sequence[float] = PROFILE_OFFSETS_S) -> dict[str, object]:
    """Simulated against real :func:`lane_change_profiles`, per side and both sides pooled.

    Per side: events and observed events per offset on both sides, the median |v_y| per
    offset, the real median's percentile bootstrap interval (``resamples`` resamples of the
    real events at ``level``; one real event carries all its offsets, so an event is the unit)
    and ``outside_s``, the offsets where the simulated median lies outside that interval.
    """
    offsets = [float(o) for o in offsets_s]
    result: dict[str, object] = {"offsets_s": offsets, "bootstrap_level": level}
    rng = np.random.default_rng(seed)
    for side in PROFILE_SIDES:
        sides = ("left", "right") if side == "both" else (side,)
        sim = np.vstack([simulated[s] for s in sides]).reshape(-1, len(offsets))
        ref = np.vstack([real[s] for s in sides]).reshape(-1, len(offsets))
        sim_median, ref_median = _nanmedian(sim, 0), _nanmedian(ref, 0)
        low = high = np.full(len(offsets), np.nan)
        if len(ref):
            draws = rng.integers(0, len(ref), size=(resamples, len(ref)))
            medians = _nanmedian(ref[draws], 1)
            tail = (1.0 - level) / 2.0
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                low, high = np.nanquantile(medians, [tail, 1.0 - tail], axis=0)
        outside = (sim_median < low) | (sim_median > high)
        result[side] = {
            "n_events_simulated": int(len(sim)),
            "n_events_real": int(len(ref)),
            "n_observed_simulated": np.sum(~np.isnan(sim), axis=0).astype(int).tolist(),
            "n_observed_real": np.sum(~np.isnan(ref), axis=0).astype(int).tolist(),
            "simulated_median": _rounded(sim_median),
            "real_median": _rounded(ref_median),
            "real_ci_low": _rounded(low),
            "real_ci_high": _rounded(high),
            "outside_s": [o for o, out in zip(offsets, outside, strict=True) if out],
        }
    return result


def lane_change_moves(vehicle: np.ndarray, frame: np.ndarray, lane_id: np.ndarray,
                      local_y: np.ndarray, interim_lanes: frozenset[int] | set[int],
                      min_dwell_frames: int,
                      local_y_span: tuple[float, float] | None = None, *,
                      events: LaneChangeEvents | None = None) -> dict[str, int]:
    """Lane-change events counted by move ``"<from lane>><to lane>"``.

    Rows of shape ``(N,)`` sorted by (vehicle, frame); events as ``preprocess`` finds them
    (:func:`laneintent.data.lanechanges.find_lane_changes`), or ``events`` when already found.
    ``local_y_span``: count only events whose crossing lies inside ``[low, high]`` (m along
    the road).
    """
    if events is None:
        events = find_lane_changes(np.asarray(vehicle), np.asarray(frame),
                                   np.asarray(lane_id), interim_lanes, min_dwell_frames)
    keep = np.ones(len(events.row), dtype=bool)
    if local_y_span is not None:
        at = np.asarray(local_y, dtype=np.float64)[events.row]
        keep = (at >= local_y_span[0]) & (at <= local_y_span[1])
    counts: dict[str, int] = {}
    for source, target in zip(events.from_lane[keep], events.to_lane[keep], strict=True):
        move = f"{int(source)}>{int(target)}"
        counts[move] = counts.get(move, 0) + 1
    return dict(sorted(counts.items()))


def partial_lanes(geometry: SiteGeometry) -> frozenset[int]:
    """Lanes (not ramps) that run along only part of the section, e.g. an auxiliary lane."""
    return frozenset(lane.lane_id for lane in geometry.lanes if not lane.interim
                     and (lane.start > 0.0 or lane.end < geometry.length))


def _touches(move: str, lanes: frozenset[int]) -> bool:
    source, target = move.split(">")
    return int(source) in lanes or int(target) in lanes


def clopper_pearson(successes: int, trials: int, level: float = 0.95
                    ) -> tuple[float, float] | None:
    """The exact binomial interval of ``successes / trials``; ``None`` without trials.

    Unlike a percentile bootstrap it does not collapse when every trial (or none) succeeds:
    6 of 6 gives [0.541, 1] at 95 %, where resampling the six gives [1, 1].
    """
    if trials <= 0:
        return None
    if not 0 <= successes <= trials:
        raise ValueError(f"successes must lie in [0, {trials}], not {successes}")
    alpha = 1.0 - level
    low = 0.0 if successes == 0 else float(
        scipy.stats.beta.ppf(alpha / 2, successes, trials - successes + 1))
    high = 1.0 if successes == trials else float(
        scipy.stats.beta.ppf(1 - alpha / 2, successes + 1, trials - successes))
    return low, high


def observed_vehicle_hours(lane_id: np.ndarray, local_y: np.ndarray,
                           interim_lanes: frozenset[int] | set[int],
                           local_y_span: tuple[float, float] | None = None) -> float:
    """Vehicle-hours of rows ``(N,)`` (one per vehicle and frame) on lanes whose changes count
    (not ``interim_lanes``), inside ``local_y_span`` (m along the road) when given: the
    exposure of a lane-change rate."""
    return (float(np.count_nonzero(_counted_rows(lane_id, local_y, interim_lanes, local_y_span)))
            * FRAME_PERIOD_S / 3600.0)


def _counted_rows(lane_id: np.ndarray, local_y: np.ndarray,
                  interim_lanes: frozenset[int] | set[int],
                  local_y_span: tuple[float, float] | None) -> np.ndarray:
    """``(N,)`` mask of the rows on a lane whose changes count, inside ``local_y_span``."""
    keep = ~np.isin(np.asarray(lane_id), np.fromiter(interim_lanes, dtype=np.int64))
    if local_y_span is not None:
        at = np.asarray(local_y, dtype=np.float64)
        keep &= (at >= local_y_span[0]) & (at <= local_y_span[1])
    return keep


def poisson_rate_interval(events: int, exposure: float, level: float = 0.95
                          ) -> tuple[float, float] | None:
    """The exact (Garwood) interval of the rate ``events / exposure``; ``None`` without
    exposure. 0 events give [0, 3.69 / exposure] at 95 %."""
    if exposure <= 0:
        return None
    if events < 0:
        raise ValueError(f"events must be >= 0, not {events}")
    alpha = 1.0 - level
    low = 0.0 if events == 0 else float(scipy.stats.chi2.ppf(alpha / 2, 2 * events)) / 2
    high = float(scipy.stats.chi2.ppf(1 - alpha / 2, 2 * events + 2)) / 2
    return low / exposure, high / exposure


def _round4(value: float | None) -> float | None:
    return None if value is None else round(float(value), 4)


def _rate(events: int, hours: float, level: float) -> dict[str, float | int | None]:
    low, high = poisson_rate_interval(events, hours, level) or (None, None)
    return {"events": int(events), "rate": _round4(events / hours) if hours > 0 else None,
            "ci_low": _round4(low), "ci_high": _round4(high)}


def compare_moves(simulated: Mapping[str, int], real: Mapping[str, int],
                  partial_lanes: frozenset[int], level: float,
                  vehicle_hours: tuple[float, float] | None = None) -> dict[str, object]:
    """Simulated against real :func:`lane_change_moves`.

    Returns both sides' event counts and move shares, the total variation distance between
    the shares (half the summed absolute difference: 0 = the same mix of moves, 1 = no move in
    common) and, for the moves that enter or leave one of ``partial_lanes``, both shares with
    the real share's Clopper-Pearson interval at ``level``. Given ``vehicle_hours``
    (simulated, real: :func:`observed_vehicle_hours` of the rows the events were counted in),
    also ``events_per_vehicle_hour``: each side's rate with its exact Poisson interval at
    ``level``, for all events and for those outside ``partial_lanes``.
    """
    n_sim, n_real = sum(simulated.values()), sum(real.values())
    moves = sorted(set(simulated) | set(real))
    sim_share = {m: simulated.get(m, 0) / n_sim if n_sim else 0.0 for m in moves}
    real_share = {m: real.get(m, 0) / n_real if n_real else 0.0 for m in moves}
    distance = (0.5 * sum(abs(sim_share[m] - real_share[m]) for m in moves)
                if n_sim and n_real else None)
    sim_partial = sum(n for m, n in simulated.items() if _touches(m, partial_lanes))
    real_partial = sum(n for m, n in real.items() if _touches(m, partial_lanes))
    low, high = clopper_pearson(real_partial, n_real, level) or (None, None)
    rates = {}
    if vehicle_hours is not None:
        sim_hours, real_hours = vehicle_hours
        rates = {"events_per_vehicle_hour": {
            "simulated_vehicle_hours": _round4(sim_hours),
            "real_vehicle_hours": _round4(real_hours),
            "all": {"simulated": _rate(n_sim, sim_hours, level),
                    "real": _rate(n_real, real_hours, level)},
            "outside_partial_lanes": {"simulated": _rate(n_sim - sim_partial, sim_hours, level),
                                      "real": _rate(n_real - real_partial, real_hours, level)},
            "level": level,
        }}
    return {
        "n_events_simulated": int(n_sim),
        "n_events_real": int(n_real),
        "simulated_share": {m: round(v, 4) for m, v in sim_share.items()},
        "real_events": {m: int(real.get(m, 0)) for m in moves},
        "total_variation": None if distance is None else round(distance, 4),
        "partial_lanes": sorted(int(lane) for lane in partial_lanes),
        "partial_lane_share": {
            "simulated": round(sim_partial / n_sim, 4) if n_sim else None,
            "real": round(real_partial / n_real, 4) if n_real else None,
            "real_ci_low": None if low is None else round(low, 4),
            "real_ci_high": None if high is None else round(high, 4),
            "level": level,
        },
        **rates,
    }


def fidelity_report(simulated: Mapping[str, np.ndarray], real: Mapping[str, np.ndarray],
                    lane_changes_per_vehicle: Mapping[str, float],
                    lane_change_direction: Mapping[str, object] | None = None,
                    lane_change_profile: Mapping[str, object] | None = None,
                    lane_change_moves: Mapping[str, object] | None = None,
                    neighbours: tuple[Mapping[str, np.ndarray], Mapping[str, np.ndarray]]
                    | None = None,
                    vehicle_lateral: Mapping[str, object] | None = None,
                    ) -> dict[str, object]:
    """``metrics/fidelity.json`` from both sides' :func:`window_measures`: every measure
    compared, plus lane changes per vehicle and (given) :func:`direction_balance`,
    :func:`compare_profiles`, :func:`compare_moves` (where the changes happen) and both
    sides' :func:`neighbour_measures` (``neighbours``: simulated, real) compared, and
    :func:`compare_lateral_motion` (``vehicle_lateral``)."""
    report: dict[str, object] = {
        "measures": compare(simulated, real),
        "lane_changes_per_vehicle": dict(lane_changes_per_vehicle),
    }
    if neighbours is not None:
        report["neighbour_lateral"] = compare(*neighbours)
    if vehicle_lateral is not None:
        report["vehicle_lateral"] = dict(vehicle_lateral)
    if lane_change_direction is not None:
        report["lane_change_direction"] = dict(lane_change_direction)
    if lane_change_profile is not None:
        report["lane_change_profile"] = dict(lane_change_profile)
    if lane_change_moves is not None:
        report["lane_change_moves"] = dict(lane_change_moves)
    return report
