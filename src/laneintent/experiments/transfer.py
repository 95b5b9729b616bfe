"""Real-road transfer: the ensemble trained on simulated data, scored on real trajectories.

The real reference sample (:mod:`laneintent.data.reference`) is windowed exactly as ``preprocess``
windows a recording (same code, same ``preprocess`` settings) except that every LK window is
kept and nothing is held out for training: all of it is test data. It is then scored like the
``evaluate`` stage's test set — on a balanced subset built as ``evaluate`` builds it, and on
all windows — plus the LK false-alarm rate and the lane-change event measures
(:mod:`laneintent.evaluation.events`).

The robustness check adds tracking noise (:func:`laneintent.data.noise.tracking_noise`) to the
sample's positions before windowing. Lane ids are kept as recorded, so both variants have the
same lane-change events and labels; only what the classifier reads differs.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pyarrow as pa

from laneintent.config import AddedNoiseConfig, EvaluateConfig, PreprocessConfig
from laneintent.data.labels import CLASS_CODES, CLASS_NAMES, LCL, LCR
from laneintent.data.lanechanges import LaneChangeEvents, find_lane_changes
from laneintent.data.noise import track_starts, tracking_noise
from laneintent.data.sites import SiteGeometry, geometry_for_recording
from laneintent.data.split import rng_for
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.io import WindowSet, read_trajectories, window_set_from_tables
from laneintent.evaluation.events import event_outcomes
from laneintent.evaluation.fidelity import (
    AUTOCORRELATION_LAGS_S,
    PROFILE_OFFSETS_S,
    lane_change_moves,
    lane_change_profiles,
    observed_vehicle_hours,
    vehicle_lateral_motion,
)
from laneintent.evaluation.metrics import LK, bootstrap_interval, lk_false_alarm_rate
from laneintent.evaluation.summary import (
    bootstrap_summary,
    classification_summary,
    ensemble_proba,
    evaluate_members,
    lane_change_event_measures,
)
from laneintent.experiments.ae_svm import balanced_test_index

HEADLINE_THRESHOLDS_S = (1.0, 2.0)
"""TTLCs that :func:`headline` reads (the issue's targets: flagged at TTLC >= 1 s, the lead of
changes observed from 2 s on); :func:`score_windows` measures them whatever else is asked."""


def with_added_noise(table: pa.Table, noise: AddedNoiseConfig, seed: int) -> pa.Table:
    """``table`` with tracking noise added to ``local_x`` and ``local_y`` (lane ids kept).

    The table must be sorted by (vehicle, frame), as canonical tables are.
    """
    vehicle = table.column("vehicle_id").to_numpy()
    starts = track_starts(vehicle)
    rng = rng_for(seed, "transfer", "added_noise")
    shape = {"correlation_s": noise.correlation_s, "jitter_std": noise.jitter_m}
    columns = {}
    for name, std in (("local_x", noise.lateral_m), ("local_y", noise.longitudinal_m)):
        values = table.column(name).to_numpy()
        columns[name] = values + tracking_noise(starts, len(values), std, rng, **shape)
    for name, values in columns.items():
        field = table.schema.field(name)
        table = table.set_column(table.schema.get_field_index(name), field,
                                 pa.array(values, type=field.type))
    return table


def reference_windows(table: pa.Table, geometry: SiteGeometry, config: PreprocessConfig,
                      seed: int) -> WindowSet:
    """Every labelled window of one real recording, built by the ``preprocess`` code.

    ``config`` is the ``preprocess`` section; only ``lk_keep`` is overridden (1: every LK
    window). The split column ``preprocess`` assigns is ignored: all windows are returned.
    """
    config = dataclasses.replace(config, lk_keep=1.0)
    recording = extract_windows(table, geometry, config, seed)
    return window_set_from_tables(recording.tables(config.row_group_windows, 1),
                                  recording.schema,
                                  f"{recording.index.site}/{recording.index.recording}")


def event_rows(windows: WindowSet, y_pred: np.ndarray) -> list[dict[str, object]]:
    """One row per lane-change event of ``windows``: where a real sample's errors sit.

    ``event`` (``vehicle@frame`` of the crossing), ``side``, ``observed_s``, ``first_flag_s``
    and ``lead_s`` (:mod:`laneintent.evaluation.events`), and ``predicted``: how many of its
    windows were predicted as each class (a wrong side is not the same miss as LK).
    """
    keys = windows.event_keys()
    outcomes = event_outcomes(keys, windows.vehicles, windows.labels, y_pred, windows.ttlc)
    is_lc = windows.labels != LK
    rows = []
    for i, event in enumerate(outcomes.event):
        predicted = np.asarray(y_pred)[is_lc & (keys == event)]
        rows.append({
            "event": str(event),
            "side": CLASS_NAMES[int(outcomes.label[i])],
            "observed_s": round(float(outcomes.observed_s[i]), 4),
            "first_flag_s": round(float(outcomes.first_flag_s[i]), 4),
            "lead_s": round(float(outcomes.lead_s[i]), 4),
            "predicted": {name: int(np.sum(predicted == code))
                          for code, name in zip(CLASS_CODES, CLASS_NAMES, strict=True)},
        })
    return rows


def recall_intervals(y_true: np.ndarray, y_pred: np.ndarray, groups: np.ndarray,
                     settings: EvaluateConfig, seed: int) -> dict[str, dict[str, float]]:
    """``recall_LCL`` / ``recall_LCR``: intervals of each lane-change class's recall, resampling
    the vehicles that have windows of that class (so every resample has some; a class without
    windows has no entry)."""
    intervals = {}
    for offset, (code, name) in enumerate(((LCL, "LCL"), (LCR, "LCR"))):
        mine = np.asarray(y_true) == code
        if not mine.any():
            continue
        hits = (np.asarray(y_pred)[mine] == code).astype(float)
        intervals[f"recall_{name}"] = bootstrap_interval(
            lambda w, h=hits: float(np.sum(w * h) / np.sum(w)), np.asarray(groups)[mine],
            n_resamples=settings.bootstrap_resamples, level=settings.bootstrap_level,
            seed=seed + 5 + offset)
    return intervals


def score_windows(windows: WindowSet, member_proba: np.ndarray, settings: EvaluateConfig,
                  thresholds_s: tuple[float, ...], seed: int,
                  purpose: str) -> dict[str, object]:
    """Everything ``metrics/transfer.json`` reports for one set of windows.

    Parameters
    ----------
    windows
        All windows of the sample (every LK window kept).
    member_proba
        ``(B, N, 3)`` member probabilities for ``windows``.
    settings
        The ``evaluate`` settings (critical TTLC, bins, bootstrap).
    thresholds_s
        TTLCs of the event "flagged" shares; :data:`HEADLINE_THRESHOLDS_S` are always added.
    seed, purpose
        ``base.seed`` and a name that seeds the balancing (as ``evaluate`` seeds its own).
    """
    y_true = windows.labels
    full = ensemble_proba(member_proba)
    y_pred = full.argmax(axis=1)
    balanced_index = balanced_test_index(y_true, seed, purpose)
    balanced = evaluate_members(y_true[balanced_index], member_proba[:, balanced_index],
                                windows.ttlc[balanced_index], windows.vehicles[balanced_index],
                                settings, seed)
    everything = classification_summary(y_true, full, windows.ttlc, settings)
    everything["bootstrap"] = bootstrap_summary(y_true, full, windows.ttlc, windows.vehicles,
                                                settings, seed)
    balanced_bootstrap = {**balanced["bootstrap"], **recall_intervals(
        y_true[balanced_index], y_pred[balanced_index], windows.vehicles[balanced_index],
        settings, seed)}
    false_alarm = lk_false_alarm_rate(y_true, y_pred)
    alarm_interval = bootstrap_interval(lambda w: lk_false_alarm_rate(y_true, y_pred, w),
                                        windows.vehicles, n_resamples=settings.bootstrap_resamples,
                                        level=settings.bootstrap_level, seed=seed + 2)
    return {
        "n_windows": int(len(windows)),
        "n_vehicles": int(len(np.unique(windows.vehicles))),
        "class_counts": windows.class_counts(),
        "balanced": {**{key: balanced[key] for key in (
            "n_windows", "class_counts", "multiclass", "adopted", "confusion", "calibration",
            "detection")}, "bootstrap": balanced_bootstrap},
        "all_windows": everything,
        "lk_false_alarm_rate": {"value": false_alarm, **alarm_interval},
        "events": lane_change_event_measures(
            windows, y_pred, settings,
            tuple(sorted(set(thresholds_s) | set(HEADLINE_THRESHOLDS_S))), seed),
        "event_rows": event_rows(windows, y_pred),
    }


def headline(result: dict) -> dict[str, object]:
    """The figures the issue's targets name, one level deep for ``dvc metrics show``."""
    balanced = result["balanced"]
    events = result["events"]
    return {
        "balanced_accuracy": balanced["multiclass"]["accuracy"],
        "adopted_f1": balanced["adopted"]["f1"],
        "lcr_recall": balanced["multiclass"]["recall"]["LCR"],
        "lcl_recall": balanced["multiclass"]["recall"]["LCL"],
        "lk_false_alarm_rate": result["lk_false_alarm_rate"]["value"],
        "flagged_ttlc_ge_1s": events["flagged"]["ttlc_ge_1s"],
        "median_lead_s": events["median_lead_s"],
        # A lead cannot exceed what was observed: most real excerpts show a change for under a
        # second, so the median over all events has a ceiling well below the 1.5 s.
        "median_lead_observed_ge_2s_s": events["median_lead_s_observed_ttlc_ge"]["2s"],
        "median_lead_ceiling_s": events["median_observed_s"],
    }


def table_events(table: pa.Table, interim_lanes: frozenset[int],
                 min_dwell_frames: int) -> LaneChangeEvents:
    """The lane changes of one canonical trajectory table, as ``preprocess`` finds them."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "lane_id"))
    return find_lane_changes(*columns, interim_lanes, min_dwell_frames)


def table_profiles(table: pa.Table, interim_lanes: frozenset[int], min_dwell_frames: int,
                   events: LaneChangeEvents | None = None) -> dict[str, np.ndarray]:
    """:func:`lane_change_profiles` of one canonical trajectory table (``events``: its
    :func:`table_events`, when already found)."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "local_x",
                                                           "lane_id"))
    return lane_change_profiles(*columns, interim_lanes, min_dwell_frames, events=events)


def table_moves(table: pa.Table, interim_lanes: frozenset[int], min_dwell_frames: int,
                local_y_span: tuple[float, float] | None = None,
                events: LaneChangeEvents | None = None) -> dict[str, int]:
    """:func:`lane_change_moves` of one canonical trajectory table (``events``: its
    :func:`table_events`, when already found)."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "lane_id",
                                                           "local_y"))
    return lane_change_moves(*columns, interim_lanes, min_dwell_frames, local_y_span,
                             events=events)


def table_vehicle_hours(table: pa.Table, interim_lanes: frozenset[int],
                        local_y_span: tuple[float, float] | None = None) -> float:
    """:func:`observed_vehicle_hours` of one canonical trajectory table."""
    return observed_vehicle_hours(table.column("lane_id").to_numpy(),
                                  table.column("local_y").to_numpy(), interim_lanes,
                                  local_y_span)


def _add_counts(total: dict[str, int], counts: dict[str, int]) -> None:
    for move, n in counts.items():
        total[move] = total.get(move, 0) + n


@dataclasses.dataclass(frozen=True)
class TrajectoryMeasures:
    """The trajectory-level fidelity measures of several recordings (:func:`trajectory_measures`).

    ``profiles``: the stacked :func:`lane_change_profiles` per side; ``moves`` and
    ``vehicle_hours``: :func:`lane_change_moves` and :func:`observed_vehicle_hours` inside the
    sample span (``sample_span``) and over the whole section (``whole_section``);
    ``lateral``: :func:`vehicle_lateral_motion` inside the sample span.
    """

    profiles: dict[str, np.ndarray]
    moves: dict[str, dict[str, int]]
    vehicle_hours: dict[str, float]
    lateral: dict[str, np.ndarray]


def table_lateral_motion(table: pa.Table, interim_lanes: frozenset[int],
                         events: LaneChangeEvents,
                         local_y_span: tuple[float, float] | None = None
                         ) -> dict[str, np.ndarray]:
    """:func:`vehicle_lateral_motion` of one canonical trajectory table and its events."""
    columns = (table.column(name).to_numpy() for name in ("vehicle_id", "frame", "local_x",
                                                           "lane_id", "local_y"))
    return vehicle_lateral_motion(*columns, interim_lanes, events, local_y_span)


_EMPTY_LATERAL = {"away": np.zeros(0), "near": np.zeros(0),
                  "lag_sums": np.zeros((0, len(AUTOCORRELATION_LAGS_S), 6)),
                  "jump_away": np.zeros(0), "jump_near": np.zeros(0),
                  "jump_counts": np.zeros((0, 7), dtype=np.int64)}
""":func:`vehicle_lateral_motion`'s result for no recordings."""


def trajectory_measures(files: list[Path], min_dwell_frames: int,
                        local_y_span: tuple[float, float]) -> TrajectoryMeasures:
    """The :class:`TrajectoryMeasures` of several recordings (trajectory files), each read and
    searched for lane changes once."""
    parts, lateral = [], []
    moves: dict[str, dict[str, int]] = {"sample_span": {}, "whole_section": {}}
    hours = {"sample_span": 0.0, "whole_section": 0.0}
    for path in files:
        geometry = geometry_for_recording(path)
        table = read_trajectories(path, geometry)
        lanes = geometry.interim_lanes
        events = table_events(table, lanes, min_dwell_frames)
        parts.append(table_profiles(table, lanes, min_dwell_frames, events))
        lateral.append(table_lateral_motion(table, lanes, events, local_y_span))
        for name, span in (("sample_span", local_y_span), ("whole_section", None)):
            _add_counts(moves[name], table_moves(table, lanes, min_dwell_frames, span, events))
            hours[name] += table_vehicle_hours(table, lanes, span)
    profiles = {side: np.vstack([p[side] for p in parts]).reshape(-1, len(PROFILE_OFFSETS_S))
                for side in ("left", "right")}
    return TrajectoryMeasures(
        profiles=profiles,
        moves={name: dict(sorted(counts.items())) for name, counts in moves.items()},
        vehicle_hours=hours,
        lateral={key: np.concatenate([part[key] for part in lateral]) if lateral else empty
                 for key, empty in _EMPTY_LATERAL.items()})
