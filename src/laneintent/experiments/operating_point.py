"""The default operating point of the stream decision, chosen on one half of a stream.

The ``operating`` stage's library: scored streams (every window of every vehicle, lane keeping
included, one per 0.1 s frame) of the simulated test vehicles and of the real sample; a
seeded split of the simulated vehicles into a *tuning* half, on which the operating curve
(:mod:`laneintent.evaluation.operating`) is swept and a point chosen by a stated target, and a
*report* half, on which the chosen point and a fixed comparison point are measured with
vehicle-bootstrap intervals; and the calibration of the probabilities under class priors on
the report half.

The stream's class shares are not the training windows' (``data`` prior): ``preprocess``
keeps only a share of the lane-keeping windows and takes them at a stride, whereas a stream
holds every window (docs/operating-point.md). The calibration is therefore reported under
``balanced`` (as trained), ``data`` and the stream's own shares.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pyarrow.compute as pc
import pyarrow.parquet as pq

from laneintent.config import OperatingConfig, PreprocessConfig
from laneintent.data.labels import LK
from laneintent.data.reference import load_reference_sample, reference_geometry
from laneintent.data.schema import FRAME_PERIOD_S
from laneintent.data.sites import geometry_for_recording
from laneintent.data.split import rng_for
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.io import read_trajectories
from laneintent.errors import DataError
from laneintent.evaluation.metrics import expected_calibration_error, reliability
from laneintent.evaluation.operating import (
    WindowStream,
    announce_stream,
    best_point,
    operating_curve,
    operating_point,
    stream_crossings,
)
from laneintent.experiments.transfer import reference_windows
from laneintent.live.events import crossing_outcomes
from laneintent.predictor import Predictor

CHUNK = 65536
"""Windows scored per call (bounds the memory of one batch)."""

PRIORS = ("balanced", "data", "stream")
"""The priors of the calibration: as trained, the training windows' shares, the stream's."""


def stream_config(preprocess: PreprocessConfig) -> PreprocessConfig:
    """``preprocess`` with one window per frame of every vehicle (a stream)."""
    return dataclasses.replace(preprocess, lk_keep=1.0, lk_stride_frames=1, lc_stride_frames=1)


def real_stream(predictor: Predictor, seed: int, sample: str | None) -> WindowStream:
    """Balanced probabilities of every window of every excerpt of the real sample
    (``sample``: an NGSIM file; ``None`` the shipped one)."""
    windows = reference_windows(load_reference_sample(sample).table, reference_geometry(),
                                stream_config(predictor.preprocess), seed)
    proba = [predictor.predict_windows(windows.sequences[i:i + CHUNK],
                                       windows.static[i:i + CHUNK])
             for i in range(0, len(windows), CHUNK)]
    return WindowStream(np.asarray(windows.vehicles), np.asarray(windows.frames),
                        np.asarray(windows.labels), np.asarray(windows.ttlc),
                        np.concatenate(proba) if proba else np.zeros((0, 3)))


def test_vehicle_keys(windows: Path, sites: Sequence[str]) -> np.ndarray:
    """The test vehicles of ``windows/<site>.parquet`` as sorted ``site/recording/id`` keys."""
    keys = []
    for site in sites:
        path = windows / f"{site}.parquet"
        if not path.exists():
            raise DataError(f"no window file of the site {site} (run the preprocess stage)",
                            path=path)
        meta = pq.read_table(path, columns=["recording", "vehicle_id", "split"])
        meta = meta.filter(pc.equal(meta["split"], "test"))
        pairs = {(str(r), int(v)) for r, v in zip(meta["recording"].to_pylist(),
                                                 meta["vehicle_id"].to_pylist(), strict=True)}
        keys += [f"{site}/{r}/{v}" for r, v in pairs]
    return np.array(sorted(keys), dtype=str)


def split_vehicles(keys: Sequence[str], share: float,
                   seed: int) -> tuple[np.ndarray, np.ndarray]:
    """``(tuning, report)``: a seeded ``share`` of ``keys`` (at least two), split in halves.

    The draw depends on ``seed`` and the set of keys only (not their order); the tuning half
    has the extra vehicle of an odd count. Both halves are sorted and disjoint.
    """
    keys = np.unique(np.asarray(keys, dtype=str))
    if len(keys) < 2:
        raise DataError(f"{len(keys)} test vehicle(s): the operating point needs at least two "
                        "(one per half)")
    n = min(len(keys), max(2, int(round(share * len(keys)))))
    drawn = keys[rng_for(seed, "operating", "vehicles").permutation(len(keys))[:n]]
    half = (n + 1) // 2
    return np.sort(drawn[:half]), np.sort(drawn[half:])


def simulated_stream(predictor: Predictor, raw: Path, sites: Sequence[str], vehicles: np.ndarray,
                     seed: int, echo: Callable[[str], None] | None = None) -> WindowStream:
    """Balanced probabilities of every window of the simulated ``vehicles``
    (``site/recording/id`` keys) in the recordings ``raw/<site>/*.parquet``.

    The whole recording is windowed (a window's neighbours are any vehicles); only the
    windows of ``vehicles`` are scored.
    """
    config = stream_config(predictor.preprocess)
    wanted = set(np.asarray(vehicles, dtype=str).tolist())
    parts: dict[str, list[np.ndarray]] = {k: [] for k in ("vehicle", "frame", "label", "ttlc",
                                                          "proba")}
    for site in sites:
        for path in sorted((raw / site).glob("*.parquet")):
            # The recording's own geometry, as preprocess reads it: highD and NGSIM files
            # are not laid out like the simulated sites.
            geometry = geometry_for_recording(path)
            ids = np.array([int(k.rsplit("/", 1)[1]) for k in wanted
                            if k.startswith(f"{site}/{path.stem}/")], dtype=np.int64)
            if len(ids) == 0:
                continue
            recording = extract_windows(read_trajectories(path, geometry), geometry, config,
                                        seed)
            index, labelled = recording.index, recording.labelled
            vehicle = index.vehicle[labelled.rows]
            keep = np.isin(vehicle, ids)
            vehicle, frame = vehicle[keep], index.frame[labelled.rows][keep]
            proba = [predictor.predict_vehicle(index, vehicle[i:i + CHUNK], frame[i:i + CHUNK])
                     for i in range(0, len(vehicle), CHUNK)]
            parts["vehicle"].append(np.char.add(f"{site}/{index.recording}/",
                                                vehicle.astype(str)))
            parts["frame"].append(frame)
            parts["label"].append(labelled.label_code[keep])
            parts["ttlc"].append(labelled.ttlc[keep])
            parts["proba"].append(np.concatenate(proba) if proba else np.zeros((0, 3)))
            if echo is not None:
                echo(f"operating: {site}/{index.recording}: {int(keep.sum())} windows scored")
    if not parts["vehicle"]:
        raise DataError(f"none of the {len(wanted)} drawn test vehicles is in a recording "
                        "(run the download stage)", path=raw)
    return WindowStream(*(np.concatenate(parts[k]) for k in ("vehicle", "frame", "label",
                                                             "ttlc", "proba")))


def subset(stream: WindowStream, vehicles: np.ndarray) -> WindowStream:
    """The windows of ``stream`` whose vehicle is one of ``vehicles``."""
    keep = np.isin(np.asarray(stream.vehicle), vehicles)
    return WindowStream(*(np.asarray(getattr(stream, k))[keep]
                          for k in ("vehicle", "frame", "label", "ttlc", "proba")))


def choose_point(points: Sequence[dict], *, max_false_alarms_per_vehicle_hour: float,
                 lead_s: float) -> tuple[dict, bool]:
    """``(point, target_reached)``: :func:`~laneintent.evaluation.operating.best_point`, or,
    when no point reaches the target, the one with the fewest false alarms per vehicle-hour
    (ties: the higher share announced ``>= lead_s`` ahead, then the earlier point)."""
    best = best_point(points, max_false_alarms_per_vehicle_hour=max_false_alarms_per_vehicle_hour,
                      lead_s=lead_s)
    if best is not None:
        return best, True
    key = f"{lead_s:g}s"
    rated = [p for p in points if p["false_alarms_per_vehicle_hour"] is not None]
    if not rated:
        raise DataError("no operating point has a false-alarm rate (the stream is empty)")
    return min(rated, key=lambda p: (p["false_alarms_per_vehicle_hour"],
                                     -(p["announced_lead_ge"].get(key) or 0.0))), False


def stream_counts(stream: WindowStream) -> dict[str, object]:
    """Windows, vehicles, vehicle-hours, class counts and lane changes of a stream."""
    codes = stream.codes()
    crossings = stream_crossings(codes, stream.frame, stream.label, stream.ttlc)
    return {"windows": len(stream), "vehicles": int(len(np.unique(codes))),
            "vehicle_hours": round(len(stream) * FRAME_PERIOD_S / 3600.0, 4),
            "class_counts": np.bincount(np.asarray(stream.label, dtype=np.int64),
                                        minlength=3).tolist(),
            "lane_changes": len(crossings)}


def window_level(stream: WindowStream, threshold: float, consecutive_steps: int,
                 horizon_frames: int) -> dict[str, float | None]:
    """Window-level figures of one point, as published detectors often quote them: the share
    of lane-keeping windows whose announcer state is a side (a false-positive rate per
    window), and the mean lead of the announced lane changes (first announcement of the
    correct side to the crossing)."""
    codes = stream.codes()
    frame = np.asarray(stream.frame, dtype=np.int64)
    state = announce_stream(codes, frame, np.asarray(stream.proba), threshold,
                            consecutive_steps)
    lk = np.asarray(stream.label) == LK
    outcomes = crossing_outcomes(stream_crossings(codes, frame, stream.label, stream.ttlc),
                                 codes, frame, state, horizon_frames)
    announced = outcomes.first_flag_s[outcomes.first_flag_s > 0]
    return {"lk_windows_announced_share": (round(float(np.mean(state[lk] != LK)), 5)
                                           if lk.any() else None),
            "mean_lead_s_announced": (round(float(np.mean(announced)), 3)
                                      if len(announced) else None)}


def calibration(stream: WindowStream, predictor: Predictor, bins: int) -> dict[str, object]:
    """ECE and top-label reliability bins of ``stream`` under each of :data:`PRIORS`."""
    counts = np.bincount(np.asarray(stream.label, dtype=np.int64), minlength=3)
    # A prior with a zero share cannot be corrected to: the stream's prior is then absent.
    shares = None if counts.min() == 0 else (counts / counts.sum()).tolist()
    ensemble = predictor.ensemble
    result: dict[str, object] = {"priors": {
        "balanced": np.round(ensemble.training_prior_, 6).tolist(),
        "data": np.round(ensemble.data_prior_, 6).tolist(),
        "stream": None if shares is None else np.round(shares, 6).tolist()}}
    for prior in PRIORS:
        target = shares if prior == "stream" else prior
        if target is None:
            result[prior] = None
            continue
        proba = ensemble.correct(np.asarray(stream.proba), target)
        result[prior] = {"ece": round(expected_calibration_error(stream.label, proba, bins), 5),
                         "reliability": reliability(stream.label, proba, bins)}
    return result


def measure_operating_point(simulated: WindowStream, tuning: np.ndarray, report: np.ndarray,
                            real: WindowStream | None, predictor: Predictor,
                            config: OperatingConfig, fixed: tuple[float, int],
                            seed: int) -> dict[str, object]:
    """Everything the ``operating`` stage reports (``metrics/details/operating.json``).

    ``simulated``: the scored windows of the drawn vehicles, ``tuning`` / ``report`` their
    halves; ``real``: the real sample's stream (``None``: not scored); ``fixed``: the
    comparison point ``(threshold, consecutive_steps)``.
    """
    options = {"horizon_frames": predictor.preprocess.horizon_frames,
               "lead_thresholds_s": (1.0, 2.0),
               "bootstrap_resamples": config.bootstrap_resamples,
               "bootstrap_level": config.bootstrap_level, "seed": seed}
    halves = {"tuning": subset(simulated, tuning), "report": subset(simulated, report)}
    # The curves' points go without intervals (the bootstrap is most of a point's cost);
    # the measured points below have them.
    grid = {**options, "bootstrap_resamples": 0}
    curves = {name: operating_curve(stream, config.thresholds, config.consecutive_steps,
                                    **grid) for name, stream in halves.items()}
    chosen, reached = choose_point(
        curves["tuning"], lead_s=config.lead_s,
        max_false_alarms_per_vehicle_hour=config.max_false_alarms_per_vehicle_hour)
    point = (chosen["threshold"], chosen["consecutive_steps"])
    sources = {"report": halves["report"]} | ({"real": real} if real is not None else {})
    measured: dict[str, object] = {}
    for name, stream in sources.items():
        measured[name] = {label: operating_point(stream, *where, **options)  # type: ignore
                          for label, where in (("chosen", point), ("fixed", fixed))}
        for label, where in (("chosen", point), ("fixed", fixed)):
            measured[name][f"{label}_window_level"] = window_level(  # type: ignore[index]
                stream, *where, options["horizon_frames"])
    if real is not None:
        curves["real"] = operating_curve(real, config.thresholds, config.consecutive_steps,
                                         **grid)
    counts = {name: stream_counts(stream) for name, stream in halves.items()}
    if real is not None:
        counts["real"] = stream_counts(real)
    return {
        "target": {"lead_s": config.lead_s,
                   "max_false_alarms_per_vehicle_hour": config.max_false_alarms_per_vehicle_hour},
        "chosen": {"threshold": point[0], "consecutive_steps": point[1],
                   "target_reached": reached, "tuning": chosen},
        "fixed": {"threshold": float(fixed[0]), "consecutive_steps": int(fixed[1])},
        "stream": {"vehicle_share": config.vehicle_share, **counts},
        **measured,
        "real": measured.get("real", "not scored"),
        "calibration": calibration(halves["report"], predictor, config.calibration_bins),
        "curves": curves,
    }


RELIABILITY_COLUMNS = ("prior", "confidence", "accuracy", "bin_lower", "count")


def reliability_rows(result: dict) -> list[dict[str, object]]:
    """Plot rows of the calibration: one per non-empty confidence bin and prior."""
    rows = []
    for prior in PRIORS:
        entry = result["calibration"].get(prior)
        if not entry:
            continue
        diagram = entry["reliability"]
        for i, lower in enumerate(diagram["bin_lower"]):
            if diagram["count"][i]:
                rows.append({"prior": prior, "confidence": round(diagram["confidence"][i], 6),
                             "accuracy": round(diagram["accuracy"][i], 6),
                             "bin_lower": round(lower, 6), "count": diagram["count"][i]})
    return rows
