"""The live loop on the tiny recorded scene: its lead times agree with ``evaluate``'s event
measures of ``preprocess``'s labelled windows of the same recording, scored offline."""

from __future__ import annotations

import dataclasses
import itertools
import json
from pathlib import Path

import numpy as np
import pytest

from laneintent.config import LiveConfig
from laneintent.data.labels import LK
from laneintent.data.sites import sim_geometry
from laneintent.data.windows.extract import extract_windows
from laneintent.data.windows.features import build_windows
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.evaluation.events import event_outcomes, event_summary
from laneintent.live.announcer import Announcer
from laneintent.live.events import crossing_outcomes, find_crossings
from laneintent.live.loop import LiveRun, live_metrics, run_replay, run_steps
from laneintent.predictor import Predictor
from tests.live.test_buffer import first_row_svs
from tests.stages.tiny import train_models

pytestmark = pytest.mark.slow
GEOMETRY = sim_geometry("us101")
CONFIG = LiveConfig(threshold=0.15, consecutive_steps=2, bootstrap_resamples=20)
"""A low threshold: the tiny models are barely trained, and announcements should happen."""


@pytest.fixture(scope="module")
def predictor(tmp_path_factory: pytest.TempPathFactory) -> Predictor:
    trained = train_models(tmp_path_factory.mktemp("tiny"))
    return Predictor.load(trained.ae.parent)


@pytest.fixture(scope="module")
def live_run(tiny_scene, predictor: Predictor) -> LiveRun:
    return run_steps(((rows, 0.0) for rows in tiny_scene.steps), predictor, GEOMETRY, CONFIG,
                     site="us101", recording="0820am-0835am", keep_windows=True)


def _offline_states(table, predictor: Predictor) -> tuple[dict, np.ndarray, np.ndarray]:
    """Every (vehicle, frame) with a full history scored in one batch from the whole table,
    then announced frame by frame: ``{(vehicle, frame): state}``, the keys' features' SVs."""
    config = predictor.preprocess
    index = TrajectoryIndex(table, GEOMETRY, config.smoothing)
    rows = np.flatnonzero(index.history_complete(np.arange(index.n_rows),
                                                 config.history_frames))
    vehicle, frame = index.vehicle[rows].astype(np.int64), index.frame[rows].astype(np.int64)
    built = build_windows(index, vehicle, frame, config)
    proba = predictor.predict_windows(built.features, built.static)
    announcer = Announcer(CONFIG.threshold, CONFIG.consecutive_steps)
    states = {}
    order = np.lexsort((vehicle, frame))
    boundaries = np.flatnonzero(np.r_[True, np.diff(frame[order]) != 0, True])
    for lo, hi in itertools.pairwise(boundaries):
        part = order[lo:hi]
        state, _ = announcer.update(int(frame[part[0]]), vehicle[part], proba[part])
        states.update(zip(zip(vehicle[part].tolist(), frame[part].tolist(), strict=True),
                          state.tolist(), strict=True))
    appears = first_row_svs(index, built.sv_ids, frame).any(axis=1)
    return states, np.column_stack([vehicle, frame])[appears], proba


def test_live_lead_times_agree_with_evaluate_event_measures_offline(
        live_run: LiveRun, predictor: Predictor) -> None:
    table = live_run.trajectory()
    scored = live_run.scored()
    live_states = dict(zip(zip(scored["vehicle"].tolist(), scored["frame"].tolist(),
                               strict=True), scored["state"].tolist(), strict=True))
    offline_states, exceptions, _ = _offline_states(table, predictor)
    assert live_states.keys() == offline_states.keys()
    # States may differ only shortly after a window of the preprocess look-ahead exception.
    suspect = {(int(v), int(f) + d) for v, f in exceptions
               for d in range(CONFIG.consecutive_steps)}
    differing = {key for key in live_states if live_states[key] != offline_states[key]}
    assert differing <= suspect

    # evaluate's event measures on preprocess's labelled LC windows, offline states.
    windows = extract_windows(table, GEOMETRY, predictor.preprocess, seed=0)
    index = windows.index
    rows = windows.labelled.rows
    lc = windows.labelled.label_code != LK
    vehicle = index.vehicle[rows][lc].astype(np.int64)
    frame = index.frame[rows][lc].astype(np.int64)
    ttlc = windows.labelled.ttlc[lc]
    crossing_frame = frame + np.rint(ttlc * 10).astype(np.int64)
    y_pred = np.array([offline_states[(v, f)] for v, f in zip(vehicle, frame, strict=True)])
    keys = vehicle * 100_000 + crossing_frame
    offline = event_outcomes(keys, vehicle, windows.labelled.label_code[lc], y_pred, ttlc)
    assert len(offline) >= 5
    assert np.count_nonzero(offline.first_flag_s) >= 2  # announced ones are compared too

    # The live figures of the same crossings.
    crossings = find_crossings(index.vehicle, index.frame, index.lane,
                               GEOMETRY.interim_lanes, predictor.preprocess.min_dwell_frames)
    live = crossing_outcomes(crossings, scored["vehicle"], scored["frame"], scored["state"],
                             horizon_frames=40)
    live_key = crossings.vehicle[live.event] * 100_000 + crossings.frame[live.event]
    live_by_key = {int(k): i for i, k in enumerate(live_key)}
    # preprocess drops candidate windows (returned/reversed within the horizon, ramps): compare
    # the events whose labelled windows are all the live loop's windows of that crossing.
    same = [i for i, key in enumerate(offline.event.tolist())
            if key in live_by_key
            and offline.n_windows[i] == live.n_windows[live_by_key[key]]
            and not any((int(offline.vehicle[i]), f) in differing
                        for f in range(key % 100_000 - 40, key % 100_000))]
    assert len(same) >= 0.8 * len(offline)
    picked = [live_by_key[int(offline.event[i])] for i in same]
    for name in ("first_flag_s", "lead_s", "observed_s", "label"):
        np.testing.assert_array_equal(getattr(live, name)[picked],
                                      getattr(offline, name)[same], err_msg=name)
    # Every preprocess event is a live crossing.
    assert set(offline.event.tolist()) <= set(live_by_key)
    summary = event_summary(offline, (1.0, 2.0))
    assert summary["n_events"] == len(offline)


def test_live_metrics_of_the_tiny_scene(live_run: LiveRun, predictor: Predictor) -> None:
    result, histogram = live_metrics(live_run, GEOMETRY, predictor, CONFIG, seed=0)
    events = result["events"]
    assert result["steps"] == 250
    assert result["windows_scored"] == len(live_run.scored()["vehicle"])
    assert result["vehicles_per_step"]["max"] >= result["windows_per_step"]["max"] > 0
    assert events["lane_changes_seen"] >= events["lane_changes_scored"] >= 3
    assert sum(row["crossings"] for row in histogram) == events["lane_changes_announced"]
    assert len(histogram) == 16  # 0.25 s bins over the 4 s horizon
    assert events["vehicle_hours"] == pytest.approx(result["windows_scored"] * 0.1 / 3600,
                                                    abs=1e-6)
    json.dumps(result)  # plain JSON types only


def test_the_replayed_fixed_point_is_what_a_live_run_at_that_point_reports(
        live_run: LiveRun, tiny_scene, predictor: Predictor) -> None:
    at_fixed = dataclasses.replace(CONFIG, threshold=0.2, consecutive_steps=1)
    run = run_steps(((rows, 0.0) for rows in tiny_scene.steps), predictor, GEOMETRY, at_fixed,
                    site="us101", recording="0820am-0835am")
    direct, _ = live_metrics(run, GEOMETRY, predictor, at_fixed, seed=0)
    result, _ = live_metrics(live_run, GEOMETRY, predictor, CONFIG, seed=0, decision="chosen",
                             fixed=(0.2, 1), curve=((0.15, 0.2), (1, 2)))
    assert direct["events"]["announcements"] > 0
    assert direct["events"]["announcements"] != result["events"]["announcements"]
    assert result["fixed"] == {"threshold": 0.2, "consecutive_steps": 1,
                               "events": direct["events"]}
    assert "false_alarms_per_vehicle_hour" in direct["events"]["bootstrap"]
    assert result["decision"] == {"source": "chosen", "threshold": 0.15,
                                  "consecutive_steps": 2}
    # The curve: thresholds innermost; its points are the runs' figures without intervals.
    curve = {(p["threshold"], p["consecutive_steps"]): p for p in result["curve"]}
    assert list(curve) == [(0.15, 1), (0.2, 1), (0.15, 2), (0.2, 2)]
    for point, events in (((0.2, 1), direct["events"]), ((0.15, 2), result["events"])):
        assert curve[point] == {"threshold": point[0], "consecutive_steps": point[1],
                                **{k: v for k, v in events.items() if k != "bootstrap"}}


def test_a_replayed_recording_gives_the_live_runs_predictions(
        live_run: LiveRun, predictor: Predictor, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setenv("LANEINTENT_PROGRESS", "lines")
    capsys.readouterr()
    replayed = run_replay(predictor, live_run.trajectory(), GEOMETRY, CONFIG, progress=True)
    # Its steps reported as they are scored: every tenth, then the closing line.
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].startswith("live us101 replay: 25/250 steps, 10 %")
    assert lines[-1].startswith("live us101 replay: done, 250/250 steps, 100 %")
    original, again = live_run.scored(), replayed.scored()
    np.testing.assert_array_equal(again["vehicle"], original["vehicle"])
    np.testing.assert_array_equal(again["frame"], original["frame"])
    np.testing.assert_array_equal(again["state"], original["state"])
    np.testing.assert_allclose(again["proba"], original["proba"], atol=1e-6)
