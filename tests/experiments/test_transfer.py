"""Transfer scoring: added noise, false alarms, and the scored sections."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.config import AddedNoiseConfig, EvaluateConfig
from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.windows.io import WindowSet
from laneintent.experiments.transfer import (
    headline,
    score_windows,
    with_added_noise,
)


def test_added_noise_moves_positions_not_lanes(trajectories) -> None:
    n = 200
    table = trajectories({"vehicle_id": np.repeat([1, 2], n // 2),
                          "frame": np.tile(np.arange(1, n // 2 + 1), 2),
                          "local_x": np.full(n, 5.0), "local_y": np.linspace(0, 200, n),
                          "lane_id": np.repeat([2, 3], n // 2)})
    noise = AddedNoiseConfig(lateral_m=0.2, longitudinal_m=0.0, correlation_s=1.0, jitter_m=0.0)
    noisy = with_added_noise(table, noise, seed=4)
    again = with_added_noise(table, noise, seed=4)
    assert noisy.equals(again)
    assert not noisy.equals(with_added_noise(table, noise, seed=5))
    dx = noisy.column("local_x").to_numpy() - 5.0
    assert 0.05 < dx.std() < 0.4
    np.testing.assert_array_equal(noisy.column("local_y"), table.column("local_y"))
    np.testing.assert_array_equal(noisy.column("lane_id"), table.column("lane_id"))
    assert noisy.schema.equals(table.schema)


def _windows() -> tuple[WindowSet, np.ndarray]:
    # 2 vehicles with one LCL event each (TTLC 0.1..0.4), 1 with an LCR event, 12 LK windows.
    labels = np.array([LCL] * 4 + [LCL] * 4 + [LCR] * 4 + [LK] * 12)
    ttlc = np.array([0.1, 0.2, 0.3, 0.4] * 3 + [6.0] * 12)
    vehicles = np.array(["a"] * 4 + ["b"] * 4 + ["c"] * 4 + ["d"] * 6 + ["e"] * 6)
    frames = np.array([109, 108, 107, 106] * 3 + list(range(12)))
    n = len(labels)
    windows = WindowSet(np.zeros((n, 20, 36), np.float32), np.zeros((n, 7), np.float32),
                        labels, ttlc, vehicles, np.full(n, "us101"), frames)
    predicted = labels.copy()
    predicted[3] = LK        # event a: wrong at TTLC 0.4 -> lead 0.3
    predicted[12:15] = LCL   # three LK windows of vehicle d raise false alarms
    proba = np.full((1, n, 3), 0.1)
    proba[0, np.arange(n), predicted] = 0.8
    return windows, proba


def test_score_windows_sections_and_values() -> None:
    windows, proba = _windows()
    settings = EvaluateConfig(bootstrap_resamples=50)
    result = score_windows(windows, proba, settings, (0.2,), seed=0, purpose="transfer")
    assert result["n_windows"] == 24 and result["n_vehicles"] == 5
    assert result["lk_false_alarm_rate"]["value"] == pytest.approx(3 / 12)
    # Balanced as evaluate balances: LK = mean LC count = ceil((8 + 4) / 2) = 6.
    assert result["balanced"]["class_counts"] == {"LCL": 8, "LK": 6, "LCR": 4}
    everything = result["all_windows"]
    assert everything["multiclass"]["accuracy"] == pytest.approx(20 / 24)
    assert everything["multiclass"]["recall"]["LCL"] == pytest.approx(7 / 8)
    events = result["events"]
    assert events["n_events"] == 3
    assert events["median_lead_s"] == 0.4  # leads 0.3, 0.4, 0.4
    # Recall intervals resample the vehicles with windows of the class: LCL from a (3 of 4
    # right) and b (4 of 4) gives 0.75 (a, a), 0.875 or 1 (b, b); LCR only from c, all right.
    boot = result["balanced"]["bootstrap"]
    assert (boot["recall_LCL"]["low"], boot["recall_LCL"]["high"]) == (0.75, 1.0)
    assert (boot["recall_LCR"]["low"], boot["recall_LCR"]["high"]) == (1.0, 1.0)
    assert set(boot) == {"accuracy", "adopted_f1", "recall_LCL", "recall_LCR"}
    assert result["event_rows"][0] == {
        "event": "a@110", "side": "LCL", "observed_s": 0.4, "first_flag_s": 0.3,
        "lead_s": 0.3, "predicted": {"LCL": 3, "LK": 1, "LCR": 0}}
    assert [(row["event"], row["side"], row["lead_s"], row["predicted"]["LCR"])
            for row in result["event_rows"][1:]] == [("b@110", "LCL", 0.4, 0),
                                                     ("c@110", "LCR", 0.4, 4)]
    # Each event observed from TTLC 0.4 s: no predictor's median lead could pass 0.4.
    assert events["median_observed_s"] == 0.4
    # The headline reads the 1 s threshold, which no event here is observed at.
    figures = headline(score_windows(windows, proba, settings, (1.0,), seed=0,
                                     purpose="transfer"))
    assert figures["median_lead_s"] == figures["median_lead_ceiling_s"] == 0.4
    assert figures["flagged_ttlc_ge_1s"] is None
    # The headline's 1 s and 2 s are measured beside the asked 0.2 s (here unobserved: None).
    assert events["flagged"] == {"ttlc_ge_0.2s": 1.0, "ttlc_ge_1s": None, "ttlc_ge_2s": None}


def test_headline_thresholds_are_measured_when_not_asked_for() -> None:
    # One LCL event observed from TTLC 2.5 s, predicted right from 2.2 s on; 4 LK windows.
    ttlc = np.round(np.arange(25, 0, -1) * 0.1, 1)
    labels = np.array([LCL] * 25 + [LK] * 4)
    n = len(labels)
    windows = WindowSet(np.zeros((n, 20, 36), np.float32), np.zeros((n, 7), np.float32),
                        labels, np.concatenate([ttlc, np.full(4, 6.0)]),
                        np.array(["a"] * 25 + ["d"] * 4), np.full(n, "us101"),
                        np.concatenate([np.arange(100, 125), np.arange(4)]))
    predicted = labels.copy()
    predicted[:3] = LK  # TTLC 2.5, 2.4, 2.3
    proba = np.full((1, n, 3), 0.1)
    proba[0, np.arange(n), predicted] = 0.8
    settings = EvaluateConfig(bootstrap_resamples=20)
    result = score_windows(windows, proba, settings, (3.0,), seed=0, purpose="transfer")
    figures = headline(result)
    assert figures["flagged_ttlc_ge_1s"] == 1.0
    assert figures["median_lead_s"] == figures["median_lead_observed_ge_2s_s"] == 2.2
    assert figures["median_lead_ceiling_s"] == 2.5
    # Observed only from 2.5 s: the asked 3 s share has no eligible event.
    assert result["events"]["flagged"] == {"ttlc_ge_1s": 1.0, "ttlc_ge_2s": 1.0,
                                           "ttlc_ge_3s": None}


def test_trajectory_measures_equal_the_per_table_measures(tmp_path) -> None:
    import pyarrow.parquet as pq

    from laneintent.data.lanechanges import LaneChangeEvents
    from laneintent.data.reference import load_reference_sample, reference_geometry
    from laneintent.experiments.transfer import (
        table_events,
        table_lateral_motion,
        table_moves,
        table_profiles,
        table_vehicle_hours,
        trajectory_measures,
    )

    # The real sample written twice as recordings: each file's events found once must give
    # what the per-table helpers give, summed over both files.
    table, geometry = load_reference_sample().table, reference_geometry()
    lanes = geometry.interim_lanes
    geometry.to_json(tmp_path / "geometry.json")
    files = [tmp_path / "a.parquet", tmp_path / "b.parquet"]
    for path in files:
        pq.write_table(table, path)
    span = (0.0, 150.0)
    measured = trajectory_measures(files, 5, span)
    profiles, moves, hours = measured.profiles, measured.moves, measured.vehicle_hours
    one = table_profiles(table, lanes, 5)
    assert profiles["left"].shape == (2 * len(one["left"]), one["left"].shape[1])
    np.testing.assert_array_equal(profiles["right"], np.vstack([one["right"]] * 2))
    whole, inside = table_moves(table, lanes, 5), table_moves(table, lanes, 5, span)
    assert sum(inside.values()) < sum(whole.values())  # the span leaves changes out
    assert moves["whole_section"] == {move: 2 * n for move, n in whole.items()}
    assert moves["sample_span"] == {move: 2 * n for move, n in inside.items()}
    # The sample's 16,443 rows, less the 45 on its ramps (lanes 7, 8), at 0.1 s each.
    assert table_vehicle_hours(table, lanes) == pytest.approx((16443 - 45) * 0.1 / 3600)
    assert hours["whole_section"] == pytest.approx(2 * table_vehicle_hours(table, lanes))
    assert 0 < hours["sample_span"] < hours["whole_section"]
    assert hours["sample_span"] == pytest.approx(2 * table_vehicle_hours(table, lanes, span))
    # The lateral motion inside the span, both files stacked.
    one_lateral = table_lateral_motion(table, lanes, table_events(table, lanes, 5), span)
    for key in ("away", "near"):
        np.testing.assert_array_equal(measured.lateral[key], np.tile(one_lateral[key], 2))
    # Events handed in are used as they are: none given, none counted.
    events = table_events(table, lanes, 5)
    assert len(events) == sum(whole.values()) == 35
    none = LaneChangeEvents(**{field: value[:0] for field, value in vars(events).items()})
    assert table_moves(table, lanes, 5, events=none) == {}
    assert table_profiles(table, lanes, 5, none)["left"].shape[0] == 0


def test_transfer_result_reports_every_variant_and_both_noises() -> None:
    from laneintent.config import TransferConfig
    from laneintent.data.reference import load_reference_sample
    from laneintent.experiments.real_road import lateral_noise_of, transfer_result
    from laneintent.headline import count_values
    from laneintent.headline import headline as metrics_headline

    windows, proba = _windows()
    settings = EvaluateConfig(bootstrap_resamples=20)
    wrong = proba.copy()
    wrong[0, 12:24] = [0.8, 0.1, 0.1]  # every LK window called LCL
    names = ("clean", "noisy", "noisy_smoothed", "heavy", "heavy_smoothed")
    scored = {name: score_windows(windows, wrong if name == "heavy" else proba, settings,
                                  (1.0,), seed=0, purpose="transfer") for name in names}
    sample = load_reference_sample()
    config = TransferConfig()
    noise = lateral_noise_of(sample, config, seed=0)
    result = transfer_result(sample, config, scored, 0.8, noise)
    assert set(names) <= set(result)
    summary = result["summary"]
    assert summary["real_heavy"]["lk_false_alarm_rate"] == 1.0
    assert summary["real"]["lk_false_alarm_rate"] == pytest.approx(3 / 12)
    assert result["heavy_noise"] == {"lateral_m": 0.15, "longitudinal_m": 0.3,
                                     "correlation_s": 1.0, "jitter_m": 0.05}
    assert result["added_noise"] == {"lateral_m": 0.01, "longitudinal_m": 0.3,
                                     "correlation_s": 1.0, "jitter_m": 0.0}
    # The lane keepers' noise beside its target: the raw rows' median 0.107 m/s; the heavy
    # noise about five times that, the fitted one the sample's own.
    assert set(noise) == {"raw_ngsim_rows", "clean", "noisy", "heavy"}
    assert noise["raw_ngsim_rows"]["abs_v_y"]["p50"] == pytest.approx(0.107, abs=0.001)
    assert noise["heavy"]["abs_v_y"]["p50"] > 4.5 * noise["raw_ngsim_rows"]["abs_v_y"]["p50"]
    assert noise["noisy"]["abs_v_y"]["p50"] == pytest.approx(
        noise["clean"]["abs_v_y"]["p50"], rel=0.02)
    # The headline: the clean figures plus one balanced accuracy per noisy variant.
    shown = metrics_headline("transfer", result)["summary"]
    assert {key: set(value) for key, value in shown.items() if isinstance(value, dict)} == {
        "real": set(summary["real"]),
        **{f"real_{name}": {"balanced_accuracy"} for name in names[1:]}}
    assert shown["real_heavy"]["balanced_accuracy"] == summary["real_heavy"]["balanced_accuracy"]
    assert count_values(metrics_headline("transfer", result)) == 9 + 4 + 2 + 3
