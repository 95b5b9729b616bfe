"""The operating curve of the stream decision: false alarms per vehicle-hour against lead.

The paper scores balanced window sets; a driver assistant runs on a stream, where most windows
are lane keeping, and decides with the live announcer (:class:`laneintent.live.announcer.
Announcer`: a side whose probability stays ``>= threshold`` for ``consecutive_steps`` scored
steps). This module replays that announcer over a stream of scored windows (every window of
every vehicle, lane keeping included, in frame order) and measures each operating point
exactly as the ``live`` stage does (:mod:`laneintent.live.events`):

- crossings are the lane changes the windows' labels name (frame of the last history step
  plus TTLC, one per vehicle, frame and side), so a crossing's scored steps are its labelled
  lane-change windows;
- lead times, the shares of lane changes announced ``>= 1 s`` / ``>= 2 s`` ahead (among those
  observed that long) and their vehicle-bootstrap intervals come from
  :func:`laneintent.live.events.lead_time_summary`;
- false alarms are unmatched announcement episodes (:func:`~laneintent.live.events.
  match_episodes`); vehicle-hours count 0.1 s per scored window; the interval of false alarms
  per vehicle-hour resamples vehicles with :func:`laneintent.evaluation.metrics.
  bootstrap_interval`.

A step without a window for the vehicle (its history not yet full, or a gap in the labelled
windows such as the TTLC range between the horizon and ``lk_ttlc_s``) resets the announcer's
counters, as in ``live``. The stream must hold one window per frame for the consecutive-steps
rule to mean "consecutive 0.1 s steps" (``lk_stride_frames = lc_stride_frames = 1``,
``lk_keep = 1``).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from laneintent.artifacts import write_text
from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FRAME_PERIOD_S
from laneintent.live.events import (
    Crossings,
    crossing_outcomes,
    false_alarm_interval,
    find_episodes,
    lead_time_summary,
    match_episodes,
)


@dataclass(frozen=True)
class WindowStream:
    """Scored windows of a stream; arrays ``(N,)`` except ``proba`` ``(N, 3)``.

    ``vehicle`` any vehicle keys (e.g. ``site/recording/id`` strings: ids restart per
    recording), ``frame`` the last history frame, ``label`` the class code, ``ttlc`` seconds
    (lane-change windows), ``proba`` the (LCL, LK, LCR) probabilities the announcer reads.
    """

    vehicle: np.ndarray
    frame: np.ndarray
    label: np.ndarray
    ttlc: np.ndarray
    proba: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.vehicle)
        for name in ("frame", "label", "ttlc"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"{name} has {len(getattr(self, name))} rows, vehicle {n}")
        if np.shape(self.proba) != (n, 3):
            raise ValueError(f"proba must have shape ({n}, 3), got {np.shape(self.proba)}")

    def __len__(self) -> int:
        return len(self.vehicle)

    def codes(self) -> np.ndarray:
        """Vehicle keys as integer codes ``0 … V-1`` (the announcer's and the matcher's ids)."""
        return np.unique(np.asarray(self.vehicle), return_inverse=True)[1].astype(np.int64)


def stream_crossings(vehicle: np.ndarray, frame: np.ndarray, label: np.ndarray,
                     ttlc: np.ndarray) -> Crossings:
    """The lane changes named by the lane-change windows: one per (vehicle, crossing frame).

    ``vehicle`` integer codes; the crossing frame is ``frame + round(ttlc / 0.1 s)`` (the
    windows' event key, :meth:`laneintent.data.windows.io.WindowSet.event_keys`), the side the
    label. Sorted by (vehicle, frame), with each vehicle's previous crossing.
    """
    vehicle = np.asarray(vehicle, dtype=np.int64)
    is_lc = np.asarray(label) != LK
    change = (np.asarray(frame, dtype=np.int64)[is_lc]
              + np.rint(np.asarray(ttlc, dtype=float)[is_lc] / FRAME_PERIOD_S).astype(np.int64))
    rows = np.unique(np.stack([vehicle[is_lc], change,
                               np.asarray(label)[is_lc].astype(np.int64)], axis=1), axis=0)
    if len(rows) == 0:
        empty = np.zeros(0, dtype=np.int64)
        return Crossings(empty, empty, empty.astype(np.int8), empty)
    v, f = rows[:, 0], rows[:, 1]
    previous = np.full(len(v), np.iinfo(np.int64).min // 2)
    same = v[1:] == v[:-1]
    previous[1:] = np.where(same, f[:-1], previous[1:])
    return Crossings(v, f, rows[:, 2].astype(np.int8), previous)


def announce_stream(vehicle: np.ndarray, frame: np.ndarray, proba: np.ndarray,
                    threshold: float, consecutive_steps: int) -> np.ndarray:
    """The live announcer's state ``(N,)`` for every window, as
    :class:`~laneintent.live.announcer.Announcer` updated frame by frame gives it.

    ``vehicle`` integer ids; at most one window per (vehicle, frame). Computed at once: per
    vehicle and side the announcer's counter is the length of the run of consecutive frames
    ending at the window with ``p >= threshold`` (a frame without a window ends a run).
    """
    vehicle = np.asarray(vehicle, dtype=np.int64)
    frame = np.asarray(frame, dtype=np.int64)
    order = np.lexsort((frame, vehicle))
    v, f = vehicle[order], frame[order]
    sides = np.asarray(proba, dtype=float)[order][:, [LCL, LCR]]
    above = sides >= threshold
    n = len(v)
    continued = np.zeros(n, dtype=bool)
    continued[1:] = (v[1:] == v[:-1]) & (f[1:] == f[:-1] + 1)
    position = np.arange(n)
    count = np.zeros((n, 2), dtype=np.int64)
    for side in range(2):
        run_on = above[:, side]
        # A run starts at an above window whose predecessor is not a continued above window.
        start = run_on.copy()
        start[1:] &= ~(continued[1:] & run_on[:-1])
        first = np.maximum.accumulate(np.where(start, position, 0))
        count[:, side] = np.where(run_on, position - first + 1, 0)
    reached = count >= consecutive_steps
    state_sorted = np.full(n, LK, dtype=np.int8)
    left_wins = reached[:, 0] & (~reached[:, 1] | (sides[:, 0] >= sides[:, 1]))
    state_sorted[reached[:, 1]] = LCR
    state_sorted[left_wins] = LCL
    state = np.empty(n, dtype=np.int8)
    state[order] = state_sorted
    return state


def operating_point(stream: WindowStream, threshold: float, consecutive_steps: int, *,
                    horizon_frames: int, lead_thresholds_s: Sequence[float] = (1.0, 2.0),
                    bootstrap_resamples: int = 1000, bootstrap_level: float = 0.95,
                    seed: int = 0) -> dict[str, object]:
    """Announce over ``stream`` at one operating point and measure it as ``live`` does.

    Returns :func:`~laneintent.live.events.lead_time_summary`'s figures plus
    ``threshold``, ``consecutive_steps``, ``bootstrap.false_alarms_per_vehicle_hour``
    (vehicles resampled, seed ``seed + 7``) and ``false_alarms_per_vehicle_hour_upper``
    (unresolved announcements counted as false alarms too). ``bootstrap_resamples = 0``: no
    intervals (a curve's points, where only the figures are drawn).
    """
    codes = stream.codes()
    frame = np.asarray(stream.frame, dtype=np.int64)
    crossings = stream_crossings(codes, frame, stream.label, stream.ttlc)
    state = announce_stream(codes, frame, np.asarray(stream.proba), threshold,
                            consecutive_steps)
    outcomes = crossing_outcomes(crossings, codes, frame, state, horizon_frames)
    episodes = find_episodes(codes, frame, state)
    n_vehicles = int(codes.max(initial=-1)) + 1
    # The vehicle is "tracked" up to its last window or crossing, whichever is later.
    last_tracked = np.full(n_vehicles, np.iinfo(np.int64).min // 2)
    np.maximum.at(last_tracked, codes, frame)
    np.maximum.at(last_tracked, crossings.vehicle, crossings.frame)
    matches = match_episodes(episodes, crossings, last_tracked, horizon_frames)
    vehicle_hours = len(stream) * FRAME_PERIOD_S / 3600.0
    summary = lead_time_summary(outcomes, len(crossings), matches, vehicle_hours,
                                lead_thresholds_s, bootstrap_resamples=bootstrap_resamples,
                                bootstrap_level=bootstrap_level, seed=seed)
    if n_vehicles and bootstrap_resamples > 0:
        summary["bootstrap"]["false_alarms_per_vehicle_hour"] = (  # type: ignore[index]
            false_alarm_interval(episodes, matches, codes,
                                 bootstrap_resamples=bootstrap_resamples,
                                 bootstrap_level=bootstrap_level, seed=seed))
    # Unresolved episodes (the vehicle leaves within the horizon) are not counted as false
    # alarms, as in live; on short excerpts they can be many: counted as false, an upper bound.
    summary["false_alarms_per_vehicle_hour_upper"] = (
        round((matches.false_alarms + matches.unresolved) / vehicle_hours, 3)
        if vehicle_hours > 0 else None)
    return {"threshold": float(threshold), "consecutive_steps": int(consecutive_steps),
            **summary}


def operating_curve(stream: WindowStream, thresholds: Sequence[float],
                    consecutive_steps: Sequence[int], **options: object) -> list[dict]:
    """:func:`operating_point` for every (threshold, consecutive_steps) pair, thresholds
    innermost; ``options`` go to :func:`operating_point`."""
    return [operating_point(stream, threshold, k, **options)  # type: ignore[arg-type]
            for k in consecutive_steps for threshold in thresholds]


def best_point(points: Sequence[dict], *, max_false_alarms_per_vehicle_hour: float = 10.0,
               lead_s: float = 1.0) -> dict | None:
    """The point of highest share announced ``>= lead_s`` ahead among those with at most
    ``max_false_alarms_per_vehicle_hour``; ties go to fewer false alarms, then to the earlier
    point. ``None`` when no point qualifies (or none has an eligible lane change)."""
    key = f"{lead_s:g}s"
    eligible = [p for p in points
                if p["false_alarms_per_vehicle_hour"] is not None
                and p["false_alarms_per_vehicle_hour"] <= max_false_alarms_per_vehicle_hour
                and p["announced_lead_ge"].get(key) is not None]
    if not eligible:
        return None
    return max(eligible, key=lambda p: (p["announced_lead_ge"][key],
                                        -p["false_alarms_per_vehicle_hour"]))


CURVE_COLUMNS = ("source", "curve", "consecutive_steps", "threshold",
                 "false_alarms_per_vehicle_hour", "announced_lead_ge_1s", "announced_lead_ge_2s")


def write_rows(rows: Sequence[dict], columns: Sequence[str], path: Path) -> None:
    """Plot rows as CSV (``None`` an empty cell), the header alone when there are none."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(columns), lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    write_text(buffer.getvalue(), path)


def curve_rows(points: Sequence[dict], source: str) -> list[dict[str, object]]:
    """Plot rows of an operating curve: one per point, ``curve`` naming source and steps."""
    return [{"source": source,
             "curve": f"{source}, {p['consecutive_steps']} step"
                      f"{'s' if p['consecutive_steps'] > 1 else ''}",
             "consecutive_steps": p["consecutive_steps"], "threshold": p["threshold"],
             "false_alarms_per_vehicle_hour": p["false_alarms_per_vehicle_hour"],
             "announced_lead_ge_1s": p["announced_lead_ge"].get("1s"),
             "announced_lead_ge_2s": p["announced_lead_ge"].get("2s")} for p in points]


def chosen_point(path: Path) -> tuple[float, int]:
    """``(threshold, consecutive_steps)`` of the point the ``operating`` stage chose, read from
    its details file (``metrics/details/operating.json``, key ``chosen``)."""
    import json

    from laneintent.errors import DataError

    try:
        chosen = json.loads(Path(path).read_text())["chosen"]
        threshold, steps = float(chosen["threshold"]), int(chosen["consecutive_steps"])
    except FileNotFoundError:
        raise DataError("no operating point (run the operating stage)", path=path) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise DataError(f"not an operating stage's details file ({type(exc).__name__}: "
                        f"{exc}); expected chosen.threshold and chosen.consecutive_steps",
                        path=path) from None
    if not (0 < threshold < 1) or steps < 1:
        raise DataError(f"chosen point {threshold} / {steps} out of range (threshold in "
                        "(0, 1), at least one step)", path=path)
    return threshold, steps
