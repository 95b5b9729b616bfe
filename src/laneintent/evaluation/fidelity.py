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
``lane_change_direction``
    Per site, left and right lane-change events and left changes per right change: simulated,
    the real sample (US-101 only) and the paper-derived target
    (:data:`laneintent.evaluation.paper.LANE_CHANGE_EVENTS`). The classifier's LCR recall
    depends on it: a simulation short of right changes trains a model that rarely says LCR.

:func:`compare` gives both sides' quantiles, the ratio of medians and 90th percentiles, the
Wasserstein-1 distance (in the measure's unit) and the two-sample Kolmogorov-Smirnov statistic.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from scipy.stats import ks_2samp, wasserstein_distance

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FEATURE_NAMES
from laneintent.data.windows.io import WindowSet

TTLC_BINS_S = ((0.0, 1.0), (1.0, 2.0), (2.0, 3.0), (3.0, 4.0))
"""TTLC bins of the lane-change measures, ``(a, b]``."""
QUANTILES = (0.1, 0.5, 0.9)

_Y = FEATURE_NAMES.index("y")
_D_Y = FEATURE_NAMES.index("d_y")
_V_Y = FEATURE_NAMES.index("v_y")
_V_X = FEATURE_NAMES.index("v_x")
_PRECEDING_DX = FEATURE_NAMES.index("preceding_dx")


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


def fidelity_report(simulated: Mapping[str, np.ndarray], real: Mapping[str, np.ndarray],
                    lane_changes_per_vehicle: Mapping[str, float],
                    lane_change_direction: Mapping[str, object] | None = None,
                    ) -> dict[str, object]:
    """``metrics/fidelity.json`` from both sides' :func:`window_measures`: every measure
    compared, plus lane changes per vehicle and (given) :func:`direction_balance`."""
    report: dict[str, object] = {
        "measures": compare(simulated, real),
        "lane_changes_per_vehicle": dict(lane_changes_per_vehicle),
    }
    if lane_change_direction is not None:
        report["lane_change_direction"] = dict(lane_change_direction)
    return report
