import json
import warnings

import numpy as np
import pytest

from laneintent.evaluation.metrics import (
    adopted_counts,
    adopted_from_counts,
    adopted_metrics,
    bootstrap_interval,
    brier_score,
    confusion,
    detection_area_between,
    detection_curve,
    earliest_detection_s,
    expected_calibration_error,
    lk_false_alarm_rate,
    multiclass_from_confusion,
    multiclass_metrics,
    reliability,
)

LCL, LK, LCR = 0, 1, 2


def test_multiclass_against_hand_computed_confusion() -> None:
    # true:  LCL LCL LCL LK LK LK LK LCR LCR
    # pred:  LCL LK  LCR LK LK LCL LK LCR LK
    y_true = np.array([LCL, LCL, LCL, LK, LK, LK, LK, LCR, LCR])
    y_pred = np.array([LCL, LK, LCR, LK, LK, LCL, LK, LCR, LK])
    assert confusion(y_true, y_pred).tolist() == [[1, 1, 1], [1, 3, 0], [0, 1, 1]]
    out = multiclass_metrics(y_true, y_pred)
    assert out["precision"] == pytest.approx({"LCL": 1 / 2, "LK": 3 / 5, "LCR": 1 / 2})
    assert out["recall"] == pytest.approx({"LCL": 1 / 3, "LK": 3 / 4, "LCR": 1 / 2})
    assert out["accuracy"] == pytest.approx(5 / 9)


def test_adopted_counts_critical_fn_only_up_to_1_5_s_inclusive() -> None:
    y_true = np.array([LCL, LCL, LCL, LCR, LCR, LK, LK, LK])
    y_pred = np.array([LCL, LK, LK, LCL, LK, LCR, LK, LK])
    ttlc = np.array([3.0, 1.5, 1.6, 0.5, 0.1, 6.0, 6.0, 6.0], dtype=np.float32)
    counts = adopted_counts(y_true, y_pred, ttlc)
    # TP: LCL→LCL. FP: LK→LCR. FN: LCL→LK at 1.5 s and LCR→LK at 0.1 s (not the one at 1.6 s).
    # Wrong direction: LCR→LCL.
    assert counts["tp"] == 1
    assert counts["fp"] == 1
    assert counts["fn"] == 2
    assert counts["wrong_direction"] == 1
    out = adopted_metrics(y_true, y_pred, ttlc)
    assert out["precision"] == pytest.approx(1 / 2)
    assert out["recall"] == pytest.approx(1 / 3)
    assert out["f1"] == pytest.approx(2 * (1 / 2) * (1 / 3) / (1 / 2 + 1 / 3))
    assert out["accuracy"] == pytest.approx(3 / 8)


def test_adopted_with_no_positive_predictions_is_zero_not_nan() -> None:
    out = adopted_from_counts({"tp": 0, "fp": 0, "fn": 3, "wrong_direction": 0,
                               "correct": 0, "total": 3})
    assert (out["precision"], out["recall"], out["f1"]) == (0.0, 0.0, 0.0)


def test_brier_of_perfect_and_uniform_predictions() -> None:
    y = np.array([0, 1, 2])
    assert brier_score(y, np.eye(3)) == 0.0
    uniform = np.full((3, 3), 1 / 3)
    assert brier_score(y, uniform) == pytest.approx((2 / 3) ** 2 + 2 * (1 / 3) ** 2)


def test_ece_of_a_calibrated_and_an_overconfident_model() -> None:
    # 10 samples at confidence 0.8, 8 correct → perfectly calibrated bin → ECE 0.
    proba = np.tile([0.8, 0.1, 0.1], (10, 1))
    y = np.array([0] * 8 + [1] * 2)
    assert expected_calibration_error(y, proba) == pytest.approx(0.0)
    # Confidence 1.0 but only half right → ECE 0.5, and 1.0 lands in the last bin.
    proba = np.tile([1.0, 0.0, 0.0], (4, 1))
    y = np.array([0, 0, 1, 1])
    assert expected_calibration_error(y, proba) == pytest.approx(0.5)
    assert reliability(y, proba)["count"][-1] == 4


def test_detection_curve_bins_by_upper_edge_and_earliest_crossing() -> None:
    y = np.array([LCL, LCL, LCR, LCR, LK])
    proba = np.array([
        [0.9, 0.1, 0.0],   # TTLC 0.1 → p(true)=0.9
        [0.7, 0.3, 0.0],   # TTLC 0.1 → 0.7
        [0.0, 0.4, 0.6],   # TTLC 0.2 → 0.6
        [0.0, 0.7, 0.3],   # TTLC 0.3 → 0.3
        [0.0, 1.0, 0.0],   # LK ignored
    ])
    ttlc = np.array([0.1, 0.1, 0.2, 0.3, 6.0], dtype=np.float32)
    curve = detection_curve(y, proba, ttlc, bin_width_s=0.1, horizon_s=0.4)
    assert curve["ttlc_s"] == pytest.approx([0.1, 0.2, 0.3, 0.4])
    assert curve["mean"][:3] == pytest.approx([0.8, 0.6, 0.3])
    assert curve["std"][0] == pytest.approx(0.1)
    assert curve["count"] == [2, 1, 1, 0]
    assert curve["mean"][3] is None
    assert earliest_detection_s(curve) == pytest.approx(0.2)


def test_detection_area_between_sums_bin_width_times_the_gap() -> None:
    ttlc = [0.1, 0.2, 0.3, 0.4]
    ensemble = {"ttlc_s": ttlc, "mean": [0.9, 0.8, None, 0.6]}
    member = {"ttlc_s": ttlc, "mean": [0.7, 0.8, 0.5, None]}
    # Bins filled in both: 0.1 (gap +0.2) and 0.2 (gap 0), each 0.1 s wide.
    assert detection_area_between(ensemble, member) == pytest.approx(0.02)
    assert detection_area_between(member, ensemble) == pytest.approx(-0.02)
    assert detection_area_between(ensemble, ensemble) == 0.0
    # Widths from consecutive labels, the first from 0: bins (0, 0.5], (0.5, 1.5].
    wide = {"ttlc_s": [0.5, 1.5], "mean": [0.6, 0.4]}
    assert detection_area_between(wide, {"ttlc_s": [0.5, 1.5], "mean": [0.5, 0.5]}) == \
        pytest.approx(0.5 * 0.1 + 1.0 * -0.1)
    assert detection_area_between(ensemble, {"ttlc_s": ttlc, "mean": [None] * 4}) is None
    with pytest.raises(ValueError, match="different TTLC bins"):
        detection_area_between(ensemble, wide)


def test_detection_area_of_a_curve_shifted_in_time_is_shift_times_its_fall() -> None:
    # Two parallel curves falling 0.1 per second, one 0.5 s "earlier" (Fig. 7's reading):
    # the area over the 4 s horizon is 0.5 s x 0.4 (the fall over the horizon) = 0.2. Both
    # stay above 0.5, so the 0.5-level detection time is 4.0 s for both (capped).
    ttlc = np.round(0.1 * np.arange(1, 41), 6)
    later = {"ttlc_s": ttlc.tolist(), "mean": (0.995 - 0.1 * (ttlc + 0.5)).tolist()}
    earlier = {"ttlc_s": ttlc.tolist(), "mean": (0.995 - 0.1 * ttlc).tolist()}
    assert detection_area_between(earlier, later) == pytest.approx(0.2)
    assert earliest_detection_s(earlier) == earliest_detection_s(later) == pytest.approx(4.0)
    # At 0.8 the threshold time is not capped: 1.9 s against 1.4 s.
    assert earliest_detection_s(earlier, 0.8) - earliest_detection_s(later, 0.8) == \
        pytest.approx(0.5)


def test_float32_ttlc_of_whole_frames_fall_in_their_own_bins() -> None:
    ttlc = np.round(np.arange(1, 41) * 0.1, 1).astype(np.float32)
    y = np.zeros(40, dtype=int)
    proba = np.tile([1.0, 0.0, 0.0], (40, 1))
    assert detection_curve(y, proba, ttlc)["count"] == [1] * 40


def test_bootstrap_is_deterministic_for_a_seed_and_brackets_the_estimate() -> None:
    rng = np.random.default_rng(1)
    correct = rng.random(400) < 0.7
    groups = np.repeat(np.arange(100), 4)

    def accuracy(weights: np.ndarray) -> float:
        return float(np.sum(weights * correct) / np.sum(weights))

    a = bootstrap_interval(accuracy, groups, n_resamples=200, seed=5)
    b = bootstrap_interval(accuracy, groups, n_resamples=200, seed=5)
    c = bootstrap_interval(accuracy, groups, n_resamples=200, seed=6)
    assert a == b
    assert a != c
    assert a["low"] < correct.mean() < a["high"]
    assert a["high"] - a["low"] < 0.2


def test_bootstrap_resamples_whole_vehicles_not_windows() -> None:
    # Vehicle a: 100 windows all right; vehicle b: 100 all wrong. Drawing two vehicles gives
    # accuracy 0, 0.5 or 1 (a quarter of the resamples each end), so the 95 % interval spans
    # [0, 1]; resampling windows would give about 0.5 +- 0.07.
    from laneintent.evaluation.metrics import bootstrap_interval

    correct = np.r_[np.ones(100), np.zeros(100)]
    groups = np.array(["a"] * 100 + ["b"] * 100)
    interval = bootstrap_interval(lambda w: float(np.sum(w * correct) / np.sum(w)), groups,
                                  n_resamples=400, seed=2)
    assert interval["low"] == 0.0 and interval["high"] == 1.0


def test_multiclass_reports_support_per_class() -> None:
    y_true = np.array([LCL, LCL, LCL, LK, LK, LK, LK, LCR, LCR])
    y_pred = np.array([LCL, LK, LCR, LK, LK, LCL, LK, LCR, LK])
    assert multiclass_metrics(y_true, y_pred)["support"] == {"LCL": 3, "LK": 4, "LCR": 2}


def test_multiclass_of_a_float32_confusion_is_computed_in_double_precision() -> None:
    # Weighted counts may come as float32; 3/5 must be the float64 0.6, not float32's 0.6000000238.
    matrix = np.array([[2.0, 0.0], [2.0, 3.0]], dtype=np.float32)
    out = multiclass_from_confusion(matrix, names=("a", "b"))
    assert out["precision"] == {"a": 1 / 2, "b": 1.0}
    assert out["recall"] == {"a": 1.0, "b": 3 / 5}
    assert out["accuracy"] == 5 / 7
    assert out["support"] == {"a": 2, "b": 5}


def test_confusion_weights_absent_classes_and_float_labels() -> None:
    y_true = [LCL, LK, LK, LCL]
    y_pred = [LCL, LK, LCL, LK]
    # Weights are added per cell; LCR never occurs but the matrix is still 3 x 3.
    weighted = confusion(y_true, y_pred, weights=np.array([2.0, 0.5, 1.0, 4.0]))
    assert weighted.tolist() == [[2.0, 4.0, 0.0], [1.0, 0.5, 0.0], [0.0, 0.0, 0.0]]
    # Labels read back as floats (or predicted by a model trained on float labels) still work.
    as_float = confusion(np.array(y_true, dtype=float), np.array(y_pred, dtype=float))
    assert as_float.tolist() == [[1, 1, 0], [1, 1, 0], [0, 0, 0]]


# y_true, y_pred, TTLC and weights of the weighted adopted-measure tests:
# 0 LCL→LCL (TP, w 2), 1 LCL→LCR and 2 LCR→LCL (wrong direction, w 1 + 3),
# 3 LCR→LK at 1.0 s (critical FN, w 0.5), 4 LK→LCL (FP, w 4), 5 LK→LK (w 1),
# 6 LCL→LK at 3.0 s (not critical, w 5).
ADOPTED_TRUE = np.array([LCL, LCL, LCR, LCR, LK, LK, LCL])
ADOPTED_PRED = np.array([LCL, LCR, LCL, LK, LCL, LK, LK])
ADOPTED_TTLC = np.array([1.0, 2.0, 0.5, 1.0, 6.0, 6.0, 3.0], dtype=np.float32)
ADOPTED_WEIGHTS = np.array([2.0, 1.0, 3.0, 0.5, 4.0, 1.0, 5.0])


def test_adopted_counts_use_the_weights() -> None:
    counts = adopted_counts(ADOPTED_TRUE, ADOPTED_PRED, ADOPTED_TTLC, weights=ADOPTED_WEIGHTS)
    assert counts == {"tp": 2.0, "fp": 4.0, "fn": 0.5, "wrong_direction": 4.0,
                      "correct": 3.0, "total": 16.5}
    unweighted = adopted_counts(ADOPTED_TRUE, ADOPTED_PRED, ADOPTED_TTLC)
    assert unweighted == {"tp": 1.0, "fp": 1.0, "fn": 1.0, "wrong_direction": 2.0,
                          "correct": 2.0, "total": 7.0}


def test_adopted_counts_sum_float32_weights_in_double_precision() -> None:
    weights = np.full(7, 0.1, dtype=np.float32)
    counts = adopted_counts(ADOPTED_TRUE, ADOPTED_PRED, ADOPTED_TTLC, weights=weights)
    w = float(np.float32(0.1))
    assert counts["total"] == pytest.approx(7 * w, rel=1e-12, abs=0)
    assert counts["wrong_direction"] == pytest.approx(2 * w, rel=1e-12, abs=0)


def test_adopted_metrics_output_keys_and_counts() -> None:
    out = adopted_metrics(ADOPTED_TRUE, ADOPTED_PRED, ADOPTED_TTLC)
    assert out == pytest.approx({"precision": 1 / 2, "recall": 1 / 2, "f1": 1 / 2,
                                 "accuracy": 2 / 7, "tp": 1, "fp": 1, "fn_critical": 1,
                                 "wrong_direction": 2})
    assert all(isinstance(out[k], int) for k in ("tp", "fp", "fn_critical", "wrong_direction"))


def test_adopted_metrics_passes_the_critical_ttlc_on() -> None:
    # With a 3 s limit the LCL→LK at 3.0 s becomes a critical FN as well.
    out = adopted_metrics(ADOPTED_TRUE, ADOPTED_PRED, ADOPTED_TTLC, critical_ttlc_s=3.0)
    assert out["fn_critical"] == 2
    assert out["recall"] == pytest.approx(1 / 3)


def test_float32_ttlc_at_the_critical_limit_counts_as_critical() -> None:
    # TTLCs are whole frames stored as float32 (float32(1.2) is 1.2000000477); a window exactly
    # at the limit is critical, also for a sweep of numpy-float limits 0.1 ... 2.0 s.
    frames = np.round(np.arange(1, 21) * 0.1, 1)
    ttlc = frames.astype(np.float32)
    y_true, y_pred = np.full(20, LCL), np.full(20, LK)
    fn = [adopted_counts(y_true, y_pred, ttlc, critical_ttlc_s=limit)["fn"] for limit in frames]
    assert fn == list(range(1, 21))
    # The float32 neighbour of 1.5 (1.5000001192) still counts as 1.5 s, 1.51 s does not.
    above_1_5 = np.nextafter(np.float32(1.5), np.float32(2.0))
    assert adopted_counts(y_true[:1], y_pred[:1], np.array([above_1_5]))["fn"] == 1
    assert adopted_counts(y_true[:1], y_pred[:1], np.array([1.51]))["fn"] == 0


def test_brier_accepts_float_labels() -> None:
    proba = np.array([[0.5, 0.5, 0.0], [0.0, 1.0, 0.0]])
    # (0.5^2 + 0.5^2) / 2 samples.
    assert brier_score(np.array([0.0, 1.0]), proba) == pytest.approx(0.25)


# Reliability example, 3 classes: confidences 0.4 (right), 0.45 (wrong: predicts LCR), 0.9 (right).
REL_PROBA = np.array([[0.4, 0.3, 0.3], [0.2, 0.35, 0.45], [0.1, 0.9, 0.0]])
REL_TRUE = np.array([LCL, LK, LK])


def test_reliability_bins_counts_confidence_and_accuracy() -> None:
    diagram = reliability(REL_TRUE, REL_PROBA, n_bins=4)
    assert diagram == {
        "bin_lower": pytest.approx([0.0, 0.25, 0.5, 0.75]),
        "bin_upper": pytest.approx([0.25, 0.5, 0.75, 1.0]),
        "confidence": [None, pytest.approx(0.425), None, pytest.approx(0.9)],
        "accuracy": [None, pytest.approx(0.5), None, pytest.approx(1.0)],
        "count": [0, 2, 0, 1],
    }
    # With two bins the confidences 0.4 and 0.45 fall in the first bin [0, 0.5].
    assert reliability(REL_TRUE, REL_PROBA, n_bins=2)["count"] == [2, 1]


def test_reliability_defaults_to_ten_bins() -> None:
    diagram = reliability(REL_TRUE, REL_PROBA)
    assert diagram["bin_upper"] == pytest.approx([0.1 * k for k in range(1, 11)])
    assert diagram["count"] == [0, 0, 0, 1, 1, 0, 0, 0, 1, 0]


def test_reliability_clamps_confidences_outside_0_1_into_the_end_bins() -> None:
    # An all-zero row has confidence 0; round-off may push a confidence just above 1.
    proba = np.array([[0.0, 0.0, 0.0], [1.0 + 1e-9, 0.0, 0.0]])
    assert reliability(np.array([LCL, LCL]), proba, n_bins=4)["count"] == [1, 0, 0, 1]


def test_ece_uses_n_bins_and_single_sample_bins() -> None:
    # Confidence 0.61 (right) and 0.69 (wrong). Ten bins: one bin, accuracy 0.5, confidence
    # 0.65 → ECE 0.15. Twenty bins: two bins, gaps 0.39 and 0.69 → ECE 0.54.
    proba = np.array([[0.61, 0.39, 0.0], [0.69, 0.31, 0.0]])
    y = np.array([LCL, LK])
    assert expected_calibration_error(y, proba) == pytest.approx(0.15)
    assert expected_calibration_error(y, proba, n_bins=20) == pytest.approx(0.54)


def test_ece_of_no_samples_is_zero() -> None:
    assert expected_calibration_error(np.array([], dtype=int), np.zeros((0, 3))) == 0.0


def test_detection_curve_clamps_out_of_range_ttlc_and_rounds_to_a_thousandth_bin() -> None:
    y = np.array([LCL] * 4)
    proba = np.tile([1.0, 0.0, 0.0], (4, 1))
    # 0 s and 5 s are outside (0, 0.4]: clamped into the first and last bins.
    assert detection_curve(y, proba, np.array([0.0, 5.0, 0.2, 0.2]), 0.1, 0.4)["count"] == \
        [1, 2, 0, 1]
    # 0.14 s lies in (0.1, 0.2]; 0.10004 s is within 1/1000 bin of the 0.1 edge and counts as it.
    assert detection_curve(y, proba, np.array([0.14, 0.10004, 0.3, 0.3]), 0.1, 0.4)["count"] == \
        [1, 1, 2, 0]


def test_detection_curve_of_float32_probabilities_is_computed_in_double_precision() -> None:
    # Models return float32; squaring in float32 would spoil the small std (by about 0.1 %).
    p = np.array([0.5, 0.502, 0.501, 0.5005], dtype=np.float32)
    proba = np.zeros((4, 3), dtype=np.float32)
    proba[:, LCR] = p
    curve = detection_curve(np.full(4, LCR), proba, np.full(4, 0.1), 0.1, 0.2)
    p64 = p.astype(np.float64)
    assert curve["mean"][0] == pytest.approx(np.mean(p64), rel=1e-9)
    assert curve["std"][0] == pytest.approx(np.std(p64), rel=1e-6)
    assert curve["mean"][1] is None and curve["std"][1] is None


def test_detection_curve_is_json_ready_and_silent_about_empty_bins() -> None:
    y = np.array([LCL, LCL])
    proba = np.array([[0.9, 0.1, 0.0], [0.7, 0.3, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        curve = detection_curve(y, proba, np.array([0.1, 0.1]), 0.1, 0.3)
    assert json.dumps(curve["count"]) == "[2, 0, 0]"
    assert json.dumps(curve["mean"][1:]) == "[null, null]"
    # Bin labels are rounded to 6 decimals, e.g. for 30 Hz frames.
    thirtieths = detection_curve(y, proba, np.array([0.1, 0.1]), 1 / 30, 0.1)
    assert thirtieths["ttlc_s"] == [0.033333, 0.066667, 0.1]


def test_earliest_detection_skips_empty_bins_and_counts_the_threshold_itself() -> None:
    curve = {"ttlc_s": [0.1, 0.2, 0.3, 0.4], "mean": [0.9, None, 0.5, 0.2]}
    assert earliest_detection_s(curve) == pytest.approx(0.3)
    assert earliest_detection_s(curve, threshold=0.6) == pytest.approx(0.1)


def test_earliest_detection_is_zero_when_the_last_bin_misses_the_threshold() -> None:
    curve = {"ttlc_s": [0.1, 0.2], "mean": [0.4, 0.9]}
    result = earliest_detection_s(curve)
    assert result == 0.0 and isinstance(result, float)


def test_earliest_detection_rejects_a_curve_with_mismatched_lengths() -> None:
    with pytest.raises(ValueError):
        earliest_detection_s({"ttlc_s": [0.1, 0.2, 0.3], "mean": [0.9, 0.8]})


def test_bootstrap_percentiles_follow_the_level() -> None:
    # A statistic that returns 0, 1, ..., 100 in turn: the 90 % interval is the 5th and 95th
    # percentile of 0..100, i.e. 5 and 95.
    calls = iter(range(101))
    interval = bootstrap_interval(lambda w: float(next(calls)), np.arange(3), n_resamples=101,
                                  level=0.9)
    assert interval == {"low": pytest.approx(5.0), "high": pytest.approx(95.0), "level": 0.9,
                        "n_resamples": 101}


def test_bootstrap_defaults_seed_0_and_1000_resamples() -> None:
    values = np.sqrt(np.arange(20.0))
    interval = bootstrap_interval(lambda w: float(np.sum(w * values) / np.sum(w)),
                                  np.arange(20))
    # Independent replay: each resample draws 20 vehicles with replacement from default_rng(0).
    rng = np.random.default_rng(0)
    means = [values[rng.integers(0, 20, 20)].mean() for _ in range(1000)]
    low, high = np.quantile(means, [0.025, 0.975])
    assert interval == {"low": pytest.approx(low), "high": pytest.approx(high), "level": 0.95,
                        "n_resamples": 1000}


def test_bootstrap_of_no_samples_passes_empty_weights() -> None:
    seen = []
    interval = bootstrap_interval(lambda w: float(seen.append(len(w)) or 0.0), np.array([]),
                                  n_resamples=3)
    assert seen == [0, 0, 0]
    assert (interval["low"], interval["high"]) == (0.0, 0.0)


def test_class_names_have_one_copy_in_data_labels() -> None:
    from laneintent.data import labels
    from laneintent.evaluation import metrics, paper, report

    # The same object, not an equal literal: a redefinition elsewhere would fail here.
    assert metrics.CLASS_NAMES is labels.CLASS_NAMES
    assert report.CLASS_NAMES is labels.CLASS_NAMES
    for table in paper.GENERALIZATION.values():
        for row in table.values():
            assert tuple(row["precision"]) == tuple(row["recall"]) == labels.CLASS_NAMES


def test_lk_false_alarm_rate_by_hand() -> None:
    y_true = np.array([LK, LK, LK, LK, LCL, LCR])
    y_pred = np.array([LK, LCL, LCR, LK, LK, LK])
    assert lk_false_alarm_rate(y_true, y_pred) == pytest.approx(0.5)
    # Weights are vehicle multiplicities: the first LK window three times -> 2 of 6.
    weights = np.array([3.0, 1.0, 1.0, 1.0, 1.0, 1.0])
    assert lk_false_alarm_rate(y_true, y_pred, weights) == pytest.approx(2 / 6)
    assert lk_false_alarm_rate(np.array([LCL]), np.array([LK])) == 0.0


def test_detection_area_between_refuses_curves_of_other_bins() -> None:
    curve = {"ttlc_s": [0.1, 0.2], "mean": [0.9, 0.8]}
    with pytest.raises(ValueError, match=r"^the two detection curves have different TTLC bins$"):
        detection_area_between(curve, {"ttlc_s": [0.1, 0.3], "mean": [0.9, 0.8]})
    # Integer labels of the same bins are the same bins.
    assert detection_area_between({"ttlc_s": [1, 2], "mean": [0.9, 0.8]},
                                  {"ttlc_s": [1.0, 2.0], "mean": [0.8, 0.8]}) == pytest.approx(0.1)
