"""Announcements matched to lane-border crossings: lead times and false alarms of a live run.

Crossings
    The lane changes of the recorded trajectory, found as ``preprocess`` finds them
    (:func:`laneintent.data.lanechanges.find_lane_changes`: the frame the vehicle's front
    centre enters the new lane, lane-id flicker shorter than ``min_dwell_frames`` removed,
    changes from or to a ramp lane excluded). Settling the lane needs ``min_dwell`` frames
    after a crossing, so crossings are read off the run's record once the run ends.

Lead time (per crossing at frame ``F`` of side ``s``)
    The vehicle's scored steps ``t = F - 1, F - 2, ...`` back to ``F - horizon`` and not before
    its previous crossing are the "windows" of the crossing, with TTLC ``(F - t) / 10`` s and
    the announcer's state at ``t`` as prediction: lead time = ``F`` minus the first step on
    which side ``s`` is announced (the largest TTLC with state ``s``; 0 when never), i.e.
    ``first_flag_s`` of :func:`laneintent.evaluation.events.event_outcomes`, the event
    measure ``evaluate`` reports. That function computes it, so the live figures and the
    offline ones of the same windows are the same numbers by construction (and a test checks
    them against ``preprocess``'s labelled windows of a recorded scene). ``lead_s`` there is
    the continuous lead (the state stays ``s`` from then until the crossing).

False alarms
    An *episode* is a run of consecutive scored steps of a vehicle with the same announced
    side; its first step is the announcement. It is *matched* when it overlaps the window of a
    crossing of its side (it was announced at some step at most ``horizon`` before a crossing
    that way); an unmatched episode whose vehicle is still tracked ``horizon`` after the
    announcement is a false alarm; one whose vehicle leaves the section (or the run ends)
    sooner is *unresolved* and not counted.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.lanechanges import LEFT, LaneChangeEvents, find_lane_changes
from laneintent.data.schema import FRAME_PERIOD_S as STEP_S
from laneintent.evaluation.events import (
    EventOutcomes,
    event_bootstrap,
    event_outcomes,
    flagged_share,
    weighted_median,
)
from laneintent.evaluation.metrics import bootstrap_interval


@dataclass(frozen=True)
class Crossings:
    """Lane-border crossings; arrays ``(E,)``: vehicle, frame ``F``, side (LCL/LCR code) and
    the vehicle's previous crossing frame (a very negative number for its first)."""

    vehicle: np.ndarray
    frame: np.ndarray
    side: np.ndarray
    previous_frame: np.ndarray

    def __len__(self) -> int:
        return len(self.vehicle)

    @classmethod
    def from_events(cls, events: LaneChangeEvents) -> Crossings:
        vehicle = np.asarray(events.vehicle_id, dtype=np.int64)
        frame = np.asarray(events.frame, dtype=np.int64)
        previous = np.full(len(vehicle), np.iinfo(np.int64).min // 2)
        same = vehicle[1:] == vehicle[:-1]
        previous[1:] = np.where(same, frame[:-1], previous[1:])
        side = np.where(np.asarray(events.direction) == LEFT, LCL, LCR).astype(np.int8)
        return cls(vehicle, frame, side, previous)


@dataclass(frozen=True)
class Episodes:
    """Announcement episodes; arrays ``(P,)``: vehicle, side, first and last frame."""

    vehicle: np.ndarray
    side: np.ndarray
    first: np.ndarray
    last: np.ndarray

    def __len__(self) -> int:
        return len(self.vehicle)


def find_crossings(vehicle: np.ndarray, frame: np.ndarray, lane: np.ndarray,
                   interim_lanes: frozenset[int] | set[int],
                   min_dwell_frames: int) -> Crossings:
    """Crossings of a trajectory, rows ``(N,)`` sorted by (vehicle, frame) (module docstring)."""
    return Crossings.from_events(find_lane_changes(vehicle, frame, lane, interim_lanes,
                                                   min_dwell_frames))


def _keys(vehicle: np.ndarray, frame: np.ndarray, span: int) -> np.ndarray:
    return np.asarray(vehicle, dtype=np.int64) * span + np.asarray(frame, dtype=np.int64)


def crossing_outcomes(crossings: Crossings, vehicle: np.ndarray, frame: np.ndarray,
                      state: np.ndarray, horizon_frames: int) -> EventOutcomes:
    """Per-crossing outcomes from the announcer states of the scored steps ``(M,)``.

    ``vehicle``, ``frame``, ``state``: one entry per scored (vehicle, frame). A crossing
    without a scored step in its window has no outcome (it is not in the result).
    """
    vehicle = np.asarray(vehicle, dtype=np.int64)
    frame = np.asarray(frame, dtype=np.int64)
    span = int(max(frame.max(initial=0), crossings.frame.max(initial=0))) + horizon_frames + 2
    scored = _keys(vehicle, frame, span)
    order = np.argsort(scored)
    scored_sorted = scored[order]
    ahead = np.arange(1, horizon_frames + 1)
    t = crossings.frame[:, None] - ahead[None, :]  # (E, H)
    in_segment = t >= crossings.previous_frame[:, None]
    query = _keys(np.broadcast_to(crossings.vehicle[:, None], t.shape), t, span)
    position = np.minimum(np.searchsorted(scored_sorted, query), max(len(scored) - 1, 0))
    found = in_segment & (len(scored) > 0)
    if len(scored):
        found &= scored_sorted[position] == query
    e, j = np.nonzero(found)
    predicted = np.asarray(state)[order][position[e, j]] if len(e) else np.zeros(0, np.int8)
    return event_outcomes(
        event_keys=e, vehicles=crossings.vehicle[e], y_true=crossings.side[e],
        y_pred=predicted, ttlc=ahead[j] * STEP_S)


def find_episodes(vehicle: np.ndarray, frame: np.ndarray, state: np.ndarray) -> Episodes:
    """Runs of consecutive frames of a vehicle with the same announced side (not LK).

    Inputs ``(M,)``, one per scored (vehicle, frame), in any order.
    """
    vehicle = np.asarray(vehicle, dtype=np.int64)
    frame = np.asarray(frame, dtype=np.int64)
    state = np.asarray(state)
    order = np.lexsort((frame, vehicle))
    vehicle, frame, state = vehicle[order], frame[order], state[order]
    on = state != LK
    starts = on.copy()
    starts[1:] &= ~((vehicle[1:] == vehicle[:-1]) & (frame[1:] == frame[:-1] + 1)
                    & (state[1:] == state[:-1]))
    ends = on.copy()
    ends[:-1] &= ~((vehicle[1:] == vehicle[:-1]) & (frame[1:] == frame[:-1] + 1)
                   & (state[1:] == state[:-1]))
    first, last = np.flatnonzero(starts), np.flatnonzero(ends)
    return Episodes(vehicle[first], state[first].astype(np.int8), frame[first], frame[last])


@dataclass(frozen=True)
class EpisodeMatches:
    """Per episode ``(P,)``: whether it was matched to a crossing, and whether its outcome is
    known (matched, or its vehicle tracked ``horizon`` after the announcement)."""

    matched: np.ndarray
    resolved: np.ndarray

    @property
    def false_alarms(self) -> int:
        return int(np.sum(~self.matched & self.resolved))

    @property
    def unresolved(self) -> int:
        return int(np.sum(~self.matched & ~self.resolved))


def match_episodes(episodes: Episodes, crossings: Crossings, last_tracked: np.ndarray,
                   horizon_frames: int) -> EpisodeMatches:
    """Match announcement episodes to crossings (module docstring).

    ``last_tracked``: last frame each vehicle id was in the section (indexed by vehicle id).
    """
    same = ((episodes.vehicle[:, None] == crossings.vehicle[None, :])
            & (episodes.side[:, None] == crossings.side[None, :]))
    window_first = np.maximum(crossings.frame - horizon_frames, crossings.previous_frame)
    window_last = crossings.frame - 1
    overlap = ((episodes.first[:, None] <= window_last[None, :])
               & (episodes.last[:, None] >= window_first[None, :]))
    matched = np.any(same & overlap, axis=1)
    tracked_long = np.asarray(last_tracked)[episodes.vehicle] >= episodes.first + horizon_frames
    return EpisodeMatches(matched=matched, resolved=matched | tracked_long)


def _rounded(value: float, digits: int = 4) -> float | None:
    return None if np.isnan(value) else round(float(value), digits)


def _interval(values: dict[str, float]) -> dict[str, float | None]:
    return {"low": _rounded(values["low"]), "high": _rounded(values["high"])}


def lead_time_summary(outcomes: EventOutcomes, n_crossings: int, matches: EpisodeMatches,
                      vehicle_hours: float, lead_thresholds_s: Sequence[float], *,
                      bootstrap_resamples: int, bootstrap_level: float,
                      seed: int) -> dict[str, object]:
    """The event figures of ``metrics/live.json`` (lead times, shares, false alarms);
    ``bootstrap_resamples = 0`` leaves out the intervals (``bootstrap`` empty)."""
    announced = outcomes.first_flag_s > 0
    common = {"n_resamples": bootstrap_resamples, "level": bootstrap_level}
    intervals: dict[str, object] = {}
    if len(outcomes) and bootstrap_resamples > 0:
        intervals["median_lead_s"] = _interval(bootstrap_interval(
            lambda w: weighted_median(outcomes.first_flag_s, w), outcomes.vehicle,
            seed=seed, **common))
        for name, values in event_bootstrap(outcomes, lead_thresholds_s,
                                            n_resamples=bootstrap_resamples,
                                            level=bootstrap_level, seed=seed + 1).items():
            key = ("median_continuous_lead_s" if name == "median_lead_s"
                   else name.replace("flagged_ttlc_ge_", "announced_lead_ge_"))
            intervals[key] = _interval(values)
    false_alarms = matches.false_alarms
    return {
        "lane_changes_seen": int(n_crossings),
        "lane_changes_scored": len(outcomes),
        "lane_changes_announced": int(announced.sum()),
        "announced_lead_ge": {
            f"{t:g}s": _rounded(flagged_share(outcomes, t)) for t in lead_thresholds_s},
        "observed_lead_ge": {
            f"{t:g}s": int(np.sum(outcomes.observed_s >= t - 1e-9)) for t in lead_thresholds_s},
        "median_lead_s": _rounded(weighted_median(outcomes.first_flag_s)),
        "median_lead_s_announced": _rounded(weighted_median(outcomes.first_flag_s[announced])),
        "median_continuous_lead_s": _rounded(weighted_median(outcomes.lead_s)),
        "announcements": len(matches.matched),
        "false_alarms": false_alarms,
        "announcements_unresolved": matches.unresolved,
        "vehicle_hours": _rounded(vehicle_hours, 6),
        "false_alarms_per_vehicle_hour": _rounded(false_alarms / vehicle_hours
                                                  if vehicle_hours > 0 else float("nan"), 3),
        "bootstrap": intervals,
    }


def false_alarm_interval(episodes: Episodes, matches: EpisodeMatches, window_vehicle: np.ndarray,
                         *, bootstrap_resamples: int, bootstrap_level: float,
                         seed: int) -> dict[str, float | None]:
    """Vehicle-bootstrap interval of false alarms per vehicle-hour.

    ``window_vehicle`` ``(M,)``: the vehicle code ``0 … V-1`` of every scored window (0.1 s
    of vehicle time each); episode vehicles are the same codes. A resample draws vehicles with
    replacement and divides their false alarms by their hours (seed ``seed + 7``).
    """
    window_vehicle = np.asarray(window_vehicle, dtype=np.int64)
    n_vehicles = int(window_vehicle.max(initial=-1)) + 1
    if n_vehicles == 0:
        return {"low": None, "high": None}
    false_alarm = ~matches.matched & matches.resolved
    alarms = np.bincount(episodes.vehicle[false_alarm], minlength=n_vehicles)[:n_vehicles]
    hours = np.bincount(window_vehicle, minlength=n_vehicles) * STEP_S / 3600.0
    rate = bootstrap_interval(lambda w: float(np.sum(w * alarms) / np.sum(w * hours)),
                              np.arange(n_vehicles), n_resamples=bootstrap_resamples,
                              level=bootstrap_level, seed=seed + 7)
    return {"low": round(rate["low"], 3), "high": round(rate["high"], 3)}


def lead_histogram(outcomes: EventOutcomes, bin_s: float,
                   horizon_s: float) -> list[dict[str, float | int]]:
    """Crossings per lead-time bin (``lead_s`` = bin start), announced ones only.

    Bins ``[k b, (k + 1) b)``, ``k b < horizon``; the horizon itself falls in the last bin.
    """
    n_bins = int(np.ceil(horizon_s / bin_s - 1e-9))
    lead = outcomes.first_flag_s[outcomes.first_flag_s > 0]
    index = np.minimum(np.floor(lead / bin_s + 1e-9).astype(np.int64), n_bins - 1)
    counts = np.bincount(index, minlength=n_bins)
    return [{"lead_s": round(k * bin_s, 6), "crossings": int(c)} for k, c in enumerate(counts)]
