"""The paper's labelling: which windows of a recording to take, with label and TTLC (§III-A).

Lanes for labels are the *settled* lanes (:func:`laneintent.data.lanechanges.settled_lanes`,
flicker shorter than ``min_dwell_s`` removed); lane-change events are changes between two
non-interim lanes (:func:`laneintent.data.lanechanges.find_lane_changes`). A window ending at
``t`` is LCL/LCR when the next event of its vehicle after ``t`` lies at most ``horizon_s``
ahead (TTLC = its frame minus ``t``, in s) and the settled lane at the end of the horizon
(or at the track's last frame, if earlier) lies left/right of the lane at ``t``; it is LK when
the settled lane stays the same over the whole, fully observed horizon (TTLC =
``lk_ttlc_s``). Windows whose vehicle returns to its lane, or passes an on/off-ramp lane,
within the horizon are neither and are dropped; windows ending on a ramp lane are none.
Dropped lane-change candidates are counted per :data:`SKIP_REASONS` in the report.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from laneintent.config import PreprocessConfig
from laneintent.data.labels import CLASS_NAMES, LCL, LCR, LK
from laneintent.data.lanechanges import (
    LEFT,
    LaneChangeEvents,
    lane_changes_from_settled,
    settled_lanes,
)
from laneintent.data.windows.index import TrajectoryIndex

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
_SHORT_HISTORY, _INTERIM_LANE, _RETURNED, _REVERSED = range(len(SKIP_REASONS))
_KEPT = -1


@dataclass(frozen=True)
class LabelledRows:
    """The labelled windows of a recording, sorted by TV row; arrays of shape ``(n,)``."""

    rows: np.ndarray
    label_code: np.ndarray
    ttlc: np.ndarray
    report: dict[str, object] = field(default_factory=dict)


@dataclass(frozen=True)
class _LaneChangeWindows:
    """Lane-change window candidates: ``event``/``reason`` per candidate ``(C,)`` (reason a
    :data:`SKIP_REASONS` index, -1 kept); ``rows``/``label``/``ttlc_frames`` per kept window."""

    event: np.ndarray
    reason: np.ndarray
    rows: np.ndarray
    label: np.ndarray
    ttlc_frames: np.ndarray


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
    settled = settled_lanes(index.vehicle, index.lane, config.min_dwell_frames)
    events = lane_changes_from_settled(index.vehicle, index.frame, settled,
                                       index.geometry.interim_lanes)
    history_ok = index.history_complete(np.arange(index.n_rows), config.history_frames)
    lane_changes = _lane_change_windows(index, config, events, settled, history_ok)
    lk_candidates = _lane_keeping_candidates(index, config, settled, history_ok)
    lk_rows = _keep_fraction(lk_candidates, config.lk_keep, rng)
    return _assemble(events, lane_changes, lk_candidates, lk_rows, config)


# -- lane changes -------------------------------------------------------------------------------


def _candidate_end_frames(index: TrajectoryIndex, events: LaneChangeEvents,
                          config: PreprocessConfig) -> tuple[np.ndarray, np.ndarray]:
    """Event and last history frame ``t`` of every lane-change candidate, ``(C,)`` each.

    ``t`` runs back from ``F - 1`` in steps of ``lc_stride_frames`` over the horizon, stopping
    at the vehicle's previous lane change.
    """
    n_events = len(events)
    event_track = index.track_of_row[events.row]
    previous_frame = np.full(n_events, np.iinfo(np.int64).min // 2)
    same = event_track[1:] == event_track[:-1]
    previous_frame[1:] = np.where(same, events.frame[:-1], previous_frame[1:])
    ahead = np.arange(1, config.horizon_frames + 1, config.lc_stride_frames)
    end_frame = events.frame[:, None] - ahead[None, :]  # (E, K)
    in_segment = end_frame >= previous_frame[:, None]
    event_of = np.broadcast_to(np.arange(n_events)[:, None], end_frame.shape)
    return event_of[in_segment], end_frame[in_segment]


def _skip_reasons(index: TrajectoryIndex, events: LaneChangeEvents, ev: np.ndarray,
                  t: np.ndarray, rows: np.ndarray, settled: np.ndarray,
                  history_ok: np.ndarray, horizon: int) -> np.ndarray:
    """:data:`SKIP_REASONS` index of each candidate (the first that applies), -1 to keep it."""
    reason = np.full(len(ev), _KEPT)
    have_row = rows >= 0
    safe = np.where(have_row, rows, events.row[ev])
    reason[~have_row | ~history_ok[safe]] = _SHORT_HISTORY
    from_lane = events.from_lane[ev]
    reason[(reason < 0) & (settled[safe] != from_lane)] = _INTERIM_LANE
    horizon_row = index.last_row_until(safe, t + horizon)
    relation = np.sign(settled[horizon_row] - settled[safe])
    direction = events.direction[ev]
    reason[(reason < 0) & (relation == 0)] = _RETURNED
    reason[(reason < 0) & (relation != 0) & (relation != direction)] = _REVERSED
    return reason


def _lane_change_windows(index: TrajectoryIndex, config: PreprocessConfig,
                         events: LaneChangeEvents, settled: np.ndarray,
                         history_ok: np.ndarray) -> _LaneChangeWindows:
    """The lane-change candidates, why each dropped one is dropped, and the kept windows."""
    ev, t = _candidate_end_frames(index, events, config)
    ttlc_frames = events.frame[ev] - t
    rows = index.rows_at(events.vehicle_id[ev], t)
    reason = _skip_reasons(index, events, ev, t, rows, settled, history_ok,
                           config.horizon_frames)
    direction = events.direction[ev]
    keep = reason < 0
    return _LaneChangeWindows(
        event=ev, reason=reason, rows=rows[keep],
        label=np.where(direction[keep] == LEFT, LCL, LCR).astype(np.int8),
        ttlc_frames=ttlc_frames[keep])


# -- lane keeping -------------------------------------------------------------------------------


def _lane_keeping_candidates(index: TrajectoryIndex, config: PreprocessConfig,
                             settled: np.ndarray, history_ok: np.ndarray) -> np.ndarray:
    """Rows on each vehicle's LK grid with a full history and the same settled, non-interim
    lane over a fully observed horizon; sorted."""
    horizon = config.horizon_frames
    interim = sorted(index.geometry.interim_lanes)
    rows_all = np.arange(index.n_rows)
    run = np.cumsum(np.r_[True, (settled[1:] != settled[:-1])
                          | (index.vehicle[1:] != index.vehicle[:-1])])
    later = np.minimum(rows_all + horizon, index.n_rows - 1)
    horizon_ok = ((rows_all + horizon <= index.last_row)
                  & (index.frame[later] - index.frame == horizon))
    same_lane = horizon_ok & (run[later] == run)
    grid = (index.frame - index.track_first_frame[index.track_of_row]
            - (config.history_frames - 1))
    on_grid = grid % config.lk_stride_frames == 0
    return np.flatnonzero(history_ok & same_lane & on_grid & ~np.isin(settled, interim))


def _keep_fraction(candidates: np.ndarray, keep: float, rng: np.random.Generator) -> np.ndarray:
    """A random ``round(keep * n)`` of the candidates, sorted (all of them when that is n)."""
    n_keep = int(np.rint(keep * len(candidates)))
    if n_keep < len(candidates):
        return np.sort(rng.choice(candidates, size=n_keep, replace=False))
    return candidates


# -- assembling ---------------------------------------------------------------------------------


def _assemble(events: LaneChangeEvents, lane_changes: _LaneChangeWindows,
              lk_candidates: np.ndarray, lk_rows: np.ndarray,
              config: PreprocessConfig) -> LabelledRows:
    """LC and LK windows merged in TV-row order, with the report."""
    all_rows = np.concatenate([lane_changes.rows, lk_rows])
    label = np.concatenate([lane_changes.label, np.full(len(lk_rows), LK, dtype=np.int8)])
    ttlc_tenths = np.concatenate([lane_changes.ttlc_frames,
                                  np.full(len(lk_rows), round(config.lk_ttlc_s * 10))])
    order = np.argsort(all_rows)
    all_rows, label, ttlc_tenths = all_rows[order], label[order], ttlc_tenths[order]
    if len(all_rows) > 1 and np.any(all_rows[1:] == all_rows[:-1]):  # pragma: no cover
        raise AssertionError("a window was labelled twice")
    report = _report(events, lane_changes, len(lk_candidates), label)
    return LabelledRows(rows=all_rows, label_code=label,
                        ttlc=(ttlc_tenths / 10.0).astype(np.float32), report=report)


def _report(events: LaneChangeEvents, lane_changes: _LaneChangeWindows, n_lk_candidates: int,
            label: np.ndarray) -> dict[str, object]:
    """Events used and skipped (by the reason of their candidate nearest the change), dropped
    candidates per :data:`SKIP_REASONS`, LK candidates and windows per class."""
    ev, reason = lane_changes.event, lane_changes.reason
    n_events = len(events)
    windows_per_event = np.bincount(ev[reason < 0], minlength=n_events)
    first_candidate = np.flatnonzero(np.r_[True, ev[1:] != ev[:-1]]) if len(ev) else ev
    event_reason = np.full(n_events, _KEPT)
    event_reason[ev[first_candidate]] = reason[first_candidate]
    skipped = windows_per_event == 0
    dropped = {name: int(np.sum(reason == i)) for i, name in enumerate(SKIP_REASONS)}
    skipped_by = {name: int(np.sum(skipped & (event_reason == i)))
                  for i, name in enumerate(SKIP_REASONS)}
    return {
        "events_left": events.n_left,
        "events_right": events.n_right,
        "events_used": int(np.sum(~skipped)),
        "events_skipped": skipped_by,
        "lc_windows_dropped": dropped,
        "lk_candidates": n_lk_candidates,
        "windows": {lab: int(np.sum(label == code)) for code, lab in enumerate(CLASS_NAMES)},
    }


__all__ = ["SKIP_REASONS", "LabelledRows", "label_windows"]
