import numpy as np
import pytest

from laneintent.metrics import (
    adopted_counts,
    adopted_from_counts,
    adopted_metrics,
    bootstrap_interval,
    brier_score,
    confusion,
    detection_curve,
    earliest_detection_s,
    expected_calibration_error,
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
    from laneintent.metrics import bootstrap_interval

    correct = np.r_[np.ones(100), np.zeros(100)]
    groups = np.array(["a"] * 100 + ["b"] * 100)
    interval = bootstrap_interval(lambda w: float(np.sum(w * correct) / np.sum(w)), groups,
                                  n_resamples=400, seed=2)
    assert interval["low"] == 0.0 and interval["high"] == 1.0
