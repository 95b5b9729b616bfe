"""Lane-change events: how early and how steadily the predictor calls each real manoeuvre.

The window measures (:mod:`laneintent.evaluation.metrics`) count windows, so a long lane change
weighs as
much as many short ones, and a prediction that flickers counts as half right. A driver
assistant needs per manoeuvre: *was it announced with the right side, and how early*. With one
LC window per frame before each lane change (``preprocess.lc_stride_frames = 1``) the windows
of an event are the predictor's output at TTLC 0.1, 0.2, ... s, as it would run online.

Per event (all LC windows sharing a vehicle and a lane-change frame):

``first_flag_s``
    The largest TTLC at which a window is predicted with the correct side (the first
    announcement, counting time towards the crossing); 0 when no window is.
``lead_s``
    The continuous lead: the largest TTLC ``t`` such that every window with TTLC ``<= t`` is
    predicted with the correct side, i.e. from ``t`` on the prediction stays correct until the
    crossing; 0 when the last window before the crossing is wrong.
``observed_s``
    The largest TTLC with a window (tracks that start late, or follow an earlier change, offer
    fewer).

Summary (:func:`event_summary`): for each threshold ``τ`` the share of events, among those
observed at TTLC ``>= τ``, whose ``first_flag_s >= τ`` ("flagged at TTLC >= τ"); the median
``lead_s`` over all events, and over the events observed at TTLC ``>= τ`` (a lead cannot exceed
what was observed: on short real excerpts most events are seen for under a second); the median
``observed_s``, the ceiling of the median lead (a predictor right at every window would reach
it, none can exceed it); 95 % intervals resample vehicles (:func:`event_bootstrap`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from laneintent.evaluation.metrics import LK, bootstrap_interval

_TTLC_DECIMALS = 6
"""TTLCs are whole frames stored as float32: compare them rounded."""


@dataclass(frozen=True)
class EventOutcomes:
    """One row per lane-change event; arrays of shape ``(E,)``.

    ``event`` the event key, ``vehicle`` its vehicle key (the bootstrap group), ``label`` the
    class code (LCL/LCR), ``n_windows``, and ``first_flag_s``, ``lead_s``, ``observed_s`` as
    defined in the module docstring.
    """

    event: np.ndarray
    vehicle: np.ndarray
    label: np.ndarray
    n_windows: np.ndarray
    first_flag_s: np.ndarray
    lead_s: np.ndarray
    observed_s: np.ndarray

    def __len__(self) -> int:
        return len(self.event)


def event_outcomes(event_keys: np.ndarray, vehicles: np.ndarray, y_true: np.ndarray,
                   y_pred: np.ndarray, ttlc: np.ndarray) -> EventOutcomes:
    """Per-event outcomes from per-window predictions.

    Parameters
    ----------
    event_keys
        ``(N,)`` event of each window (equal keys = one lane change); LK windows are ignored.
    vehicles
        ``(N,)`` vehicle key of each window.
    y_true, y_pred
        ``(N,)`` true and predicted class codes.
    ttlc
        ``(N,)`` time to the lane change, seconds.
    """
    y_true = np.asarray(y_true, dtype=np.int64)
    is_lc = y_true != LK
    keys = np.asarray(event_keys)[is_lc]
    t = np.round(np.asarray(ttlc, dtype=float)[is_lc], _TTLC_DECIMALS)
    correct = (np.asarray(y_pred)[is_lc] == y_true[is_lc])
    labels = y_true[is_lc]
    groups = np.asarray(vehicles)[is_lc]
    events, index = np.unique(keys, return_inverse=True)
    n_events = len(events)
    # Each event's windows in ascending TTLC: the run of correct windows from the crossing
    # backwards ends at the first wrong one.
    order = np.lexsort((t, index))
    index, t, correct = index[order], t[order], correct[order]
    labels, groups = labels[order], groups[order]
    starts = np.flatnonzero(np.r_[True, index[1:] != index[:-1]]) if len(index) else index
    n_windows = np.diff(np.append(starts, len(index)))
    observed = np.zeros(n_events)
    np.maximum.at(observed, index, t)
    first_flag = np.zeros(n_events)
    np.maximum.at(first_flag, index, np.where(correct, t, 0.0))
    # Position of each window inside its event, and the first wrong position per event.
    position = np.arange(len(index)) - np.repeat(starts, n_windows)
    first_wrong = np.full(n_events, np.iinfo(np.int64).max)
    np.minimum.at(first_wrong, index, np.where(correct, np.iinfo(np.int64).max, position))
    in_run = position < first_wrong[index]
    lead = np.zeros(n_events)
    np.maximum.at(lead, index, np.where(in_run, t, 0.0))
    return EventOutcomes(event=events, vehicle=groups[starts], label=labels[starts],
                         n_windows=n_windows, first_flag_s=first_flag, lead_s=lead,
                         observed_s=observed)


def flagged_share(outcomes: EventOutcomes, threshold_s: float,
                  weights: np.ndarray | None = None) -> float:
    """Share of events observed at TTLC ``>= threshold_s`` first flagged at or before it.

    ``weights`` (per event) are bootstrap multiplicities; ``nan`` when no event qualifies.
    """
    w = np.ones(len(outcomes)) if weights is None else np.asarray(weights, dtype=float)
    eligible = outcomes.observed_s >= threshold_s - 1e-9
    total = float(np.sum(w[eligible]))
    if total == 0:
        return float("nan")
    return float(np.sum(w[eligible & (outcomes.first_flag_s >= threshold_s - 1e-9)]) / total)


def weighted_median(values: np.ndarray, weights: np.ndarray | None = None) -> float:
    """Median of ``values`` with integer-like ``weights`` (multiplicities); ``nan`` if empty."""
    values = np.asarray(values, dtype=float)
    w = np.ones(len(values)) if weights is None else np.asarray(weights, dtype=float)
    keep = w > 0
    values, w = values[keep], w[keep]
    if len(values) == 0:
        return float("nan")
    order = np.argsort(values, kind="stable")
    values, w = values[order], w[order]
    cumulative = np.cumsum(w)
    half = cumulative[-1] / 2.0
    # With multiplicities this equals np.median of the expanded sample.
    low = values[np.searchsorted(cumulative, half, side="left")]
    high = values[np.searchsorted(cumulative, half, side="right")] if cumulative[-1] % 2 == 0 \
        else low
    return float((low + high) / 2.0)


def _rounded(value: float) -> float | None:
    return None if np.isnan(value) else round(float(value), 4)


def event_summary(outcomes: EventOutcomes,
                  thresholds_s: Sequence[float] = (1.0, 2.0, 3.0)) -> dict[str, object]:
    """The event measures of one prediction (see the module docstring)."""
    by_class = {}
    for code, name in ((0, "LCL"), (2, "LCR")):
        mask = outcomes.label == code
        part = EventOutcomes(*(getattr(outcomes, f)[mask] for f in (
            "event", "vehicle", "label", "n_windows", "first_flag_s", "lead_s", "observed_s")))
        by_class[name] = {
            "n_events": int(mask.sum()),
            "median_lead_s": _rounded(weighted_median(part.lead_s)),
            **{f"flagged_ttlc_ge_{t:g}s": _rounded(flagged_share(part, t)) for t in thresholds_s},
        }
    return {
        "n_events": len(outcomes),
        "n_observed_ttlc_ge": {f"{t:g}s": int(np.sum(outcomes.observed_s >= t - 1e-9))
                               for t in thresholds_s},
        "flagged": {f"ttlc_ge_{t:g}s": _rounded(flagged_share(outcomes, t))
                    for t in thresholds_s},
        "median_lead_s": _rounded(weighted_median(outcomes.lead_s)),
        "median_lead_s_observed_ttlc_ge": {
            f"{t:g}s": _rounded(weighted_median(
                outcomes.lead_s[outcomes.observed_s >= t - 1e-9])) for t in thresholds_s},
        "median_observed_s": _rounded(weighted_median(outcomes.observed_s)),
        "mean_lead_s": _rounded(float(np.mean(outcomes.lead_s)) if len(outcomes)
                                else float("nan")),
        "by_class": by_class,
    }


def event_bootstrap(outcomes: EventOutcomes, thresholds_s: Sequence[float], *,
                    n_resamples: int, level: float, seed: int) -> dict[str, dict[str, float]]:
    """Intervals of the flagged shares and the median lead, resampling vehicles."""
    if len(outcomes) == 0:
        return {}
    # The samples are events, grouped by vehicle: each weight is how often the event's vehicle
    # was drawn.
    common = {"n_resamples": n_resamples, "level": level}
    result = {
        "median_lead_s": bootstrap_interval(
            lambda w: weighted_median(outcomes.lead_s, w), outcomes.vehicle,
            seed=seed, **common),
    }
    for k, threshold in enumerate(thresholds_s):
        result[f"flagged_ttlc_ge_{threshold:g}s"] = bootstrap_interval(
            lambda w, t=threshold: _nan_safe(flagged_share(outcomes, t, w)),
            outcomes.vehicle, seed=seed + 1 + k, **common)
    return result


def _nan_safe(value: float) -> float:
    """A resample without an eligible event contributes 0 (no event flagged)."""
    return 0.0 if np.isnan(value) else value
