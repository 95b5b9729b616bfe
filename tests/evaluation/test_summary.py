from dataclasses import dataclass

import numpy as np
import pytest

from laneintent.evaluation.metrics import multiclass_metrics
from laneintent.evaluation.summary import (
    EvaluateConfig,
    bootstrap_summary,
    classification_summary,
    ensemble_proba,
    evaluate_members,
    lane_change_event_measures,
)


def _scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    n, members = 300, 4
    y = rng.integers(0, 3, n)
    logits = rng.normal(size=(members, n, 3))
    logits[:, np.arange(n), y] += 1.0
    proba = np.exp(logits) / np.exp(logits).sum(axis=2, keepdims=True)
    ttlc = np.where(y == 1, 6.0, np.round(rng.uniform(0.1, 4.0, n), 1))
    groups = rng.integers(0, 60, n)
    return y, proba, ttlc, groups


def test_by_members_prefixes_match_direct_computation() -> None:
    y, proba, ttlc, groups = _scene()
    settings = EvaluateConfig(bootstrap_resamples=50)
    out = evaluate_members(y, proba, ttlc, groups, settings, seed=1)
    assert [row["n_members"] for row in out["by_members"]] == [1, 2, 3, 4]
    first = multiclass_metrics(y, proba[0].argmax(axis=1))
    assert out["by_members"][0]["multiclass"]["accuracy"] == pytest.approx(first["accuracy"])
    two = multiclass_metrics(y, ensemble_proba(proba, 2).argmax(axis=1))
    assert out["by_members"][1]["multiclass"]["recall"] == pytest.approx(two["recall"])
    assert out["by_members"][-1]["adopted"] == out["adopted"]
    assert sum(out["class_counts"].values()) == len(y)
    low, high = out["bootstrap"]["accuracy"]["low"], out["bootstrap"]["accuracy"]["high"]
    assert low <= out["multiclass"]["accuracy"] <= high


def test_same_seed_same_result_and_member_choice_follows_seed() -> None:
    y, proba, ttlc, groups = _scene()
    settings = EvaluateConfig(bootstrap_resamples=30)
    a = evaluate_members(y, proba, ttlc, groups, settings, seed=3)
    b = evaluate_members(y, proba, ttlc, groups, settings, seed=3)
    assert a == b
    assert a["calibration"]["member"]["index"] == a["detection"]["member_index"]
    expected = int(np.random.default_rng(3).integers(proba.shape[0]))
    assert a["calibration"]["member"]["index"] == expected


def test_soft_voting_is_the_arithmetic_mean_not_a_product_of_probabilities() -> None:
    # Member 0 is sure of LCL, member 1 splits LK/LCR and almost rules LCL out. The mean
    # vote is LCL (0.45 vs 0.275); a vote on summed log-probabilities would say LK.
    members = np.array([[[0.9, 0.05, 0.05]], [[0.0001, 0.4999, 0.5]]])
    np.testing.assert_allclose(ensemble_proba(members), [[0.45005, 0.27495, 0.275]])
    assert ensemble_proba(members).argmax(axis=1).tolist() == [0]
    assert ensemble_proba(members, 1).tolist() == [[0.9, 0.05, 0.05]]
    result = evaluate_members(np.array([0]), members, np.array([1.0]), np.array(["v"]),
                              EvaluateConfig(bootstrap_resamples=20), seed=0)
    assert result["confusion"] == [[1, 0, 0], [0, 0, 0], [0, 0, 0]]
    assert [row["multiclass"]["accuracy"] for row in result["by_members"]] == [1.0, 1.0]


# Two members, six windows (two per class). Ensemble (mean) probabilities, by hand:
#   row  y  TTLC  ensemble               pred  confidence
#   0    0  0.5   [0.725 0.175 0.1  ]    0     0.725
#   1    0  1.5   [0.3   0.575 0.125]    1     0.575  LC as LK, TTLC > 1.0 s: no FN
#   2    1  6.0   [0.125 0.775 0.1  ]    1     0.775
#   3    1  6.0   [0.405 0.495 0.1  ]    1     0.495
#   4    2  1.0   [0.1   0.525 0.375]    1     0.525  LC as LK, TTLC <= 1.0 s: critical FN
#   5    2  2.0   [0.075 0.2   0.725]    2     0.725
_MEMBER_0 = [[0.8, 0.1, 0.1], [0.4, 0.5, 0.1], [0.1, 0.8, 0.1],
             [0.66, 0.24, 0.1], [0.1, 0.2, 0.7], [0.1, 0.3, 0.6]]
_MEMBER_1 = [[0.65, 0.25, 0.1], [0.2, 0.65, 0.15], [0.15, 0.75, 0.1],
             [0.15, 0.75, 0.1], [0.1, 0.85, 0.05], [0.05, 0.1, 0.85]]
_Y = [0, 0, 1, 1, 2, 2]
_TTLC = [0.5, 1.5, 6.0, 6.0, 1.0, 2.0]
# Every setting differs from its default, so a setting that is not passed on shows (with the
# default ten calibration bins, 0.495 and 0.775 would fall in bins of their own).
_SETTINGS = EvaluateConfig(critical_ttlc_s=1.0, ttlc_bin_s=0.5, horizon_s=2.0,
                           calibration_bins=5, bootstrap_resamples=20, bootstrap_level=0.8)


def test_evaluate_members_reports_hand_computed_measures() -> None:
    members = np.array([_MEMBER_0, _MEMBER_1])
    # Label codes as read from a float column; one vehicle, so every bootstrap resample is
    # the whole test set and the intervals collapse onto the point estimates.
    y = np.array(_Y, dtype=float)
    out = evaluate_members(y, members, np.array(_TTLC), np.array(["v"] * 6), _SETTINGS, seed=0)
    assert set(out) == {"n_members", "n_windows", "class_counts", "multiclass", "adopted",
                        "confusion", "by_members", "calibration", "detection", "bootstrap"}
    assert out["n_members"] == 2
    assert out["n_windows"] == 6
    assert out["class_counts"] == {"LCL": 2, "LK": 2, "LCR": 2}
    assert out["confusion"] == [[1, 1, 0], [0, 2, 0], [0, 1, 1]]
    assert out["multiclass"]["accuracy"] == pytest.approx(4 / 6)
    assert out["multiclass"]["recall"] == pytest.approx({"LCL": 0.5, "LK": 1.0, "LCR": 0.5})
    # tp = rows 0, 5; no LK predicted as LC; row 4 is the only critical FN at 1.0 s.
    assert out["adopted"] == pytest.approx({
        "precision": 1.0, "recall": 2 / 3, "f1": 0.8, "accuracy": 4 / 6,
        "tp": 2, "fp": 0, "fn_critical": 1, "wrong_direction": 0})
    # Member 0 alone: rows 0, 4, 5 right (tp 3), row 3 an LK called LCL (fp 1), row 1's
    # LK call at 1.5 s is not critical.
    first = out["by_members"][0]
    assert first["n_members"] == 1
    assert first["adopted"] == pytest.approx({
        "precision": 0.75, "recall": 1.0, "f1": 6 / 7, "accuracy": 4 / 6,
        "tp": 3, "fp": 1, "fn_critical": 0, "wrong_direction": 0})
    assert out["by_members"][1]["adopted"] == out["adopted"]

    # seed 0 picks member 1 (numpy's default_rng(0).integers(2)).
    assert out["detection"]["member_index"] == out["calibration"]["member"]["index"] == 1
    # 0.5 s TTLC bins up to 2.0 s, one LC window in each; p(true class) per bin.
    ensemble_curve = out["detection"]["ensemble"]
    assert ensemble_curve["ttlc_s"] == [0.5, 1.0, 1.5, 2.0]
    assert ensemble_curve["count"] == [1, 1, 1, 1]
    assert ensemble_curve["mean"] == pytest.approx([0.725, 0.375, 0.3, 0.725])
    assert ensemble_curve["earliest_detection_s"] == 0.5
    member_curve = out["detection"]["member"]
    assert member_curve["mean"] == pytest.approx([0.65, 0.05, 0.2, 0.85])
    assert member_curve["earliest_detection_s"] == 0.5

    # Five confidence bins of width 0.2: rows 1, 3, 4 in (0.4, 0.6], rows 0, 2, 5 in (0.6, 0.8].
    ensemble = out["calibration"]["ensemble"]
    assert ensemble["reliability"]["count"] == [0, 0, 3, 3, 0]
    assert ensemble["reliability"]["accuracy"] == pytest.approx([None, None, 1 / 3, 1.0, None])
    assert ensemble["reliability"]["confidence"] == pytest.approx(
        [None, None, 1.595 / 3, 2.225 / 3, None])
    assert ensemble["ece"] == pytest.approx(0.5 * (1.595 / 3 - 1 / 3) + 0.5 * (1 - 2.225 / 3))
    assert ensemble["brier"] == pytest.approx(2.2553 / 6)
    # Member 1: confidences 0.65, 0.65, 0.75, 0.75 (3 of 4 right) and 0.85, 0.85 (1 of 2).
    member = out["calibration"]["member"]
    assert member["reliability"]["count"] == [0, 0, 0, 4, 2]
    assert member["reliability"]["accuracy"] == pytest.approx([None, None, None, 0.75, 0.5])
    assert member["ece"] == pytest.approx(4 / 6 * (0.75 - 0.7) + 2 / 6 * (0.85 - 0.5))
    one_hot = np.eye(3)[_Y]
    assert member["brier"] == pytest.approx(np.mean(np.sum((members[1] - one_hot) ** 2, axis=1)))

    assert out["bootstrap"] == {
        "accuracy": pytest.approx({"low": 4 / 6, "high": 4 / 6, "level": 0.8, "n_resamples": 20}),
        "adopted_f1": pytest.approx({"low": 0.8, "high": 0.8, "level": 0.8, "n_resamples": 20}),
    }


def test_one_random_member_is_drawn_from_the_seed() -> None:
    members = np.array([_MEMBER_0, _MEMBER_1, _MEMBER_0, _MEMBER_1])
    settings = EvaluateConfig(bootstrap_resamples=10)
    drawn = [evaluate_members(np.array(_Y), members, np.array(_TTLC), np.arange(6), settings,
                              seed)["calibration"]["member"]["index"] for seed in range(10)]
    assert drawn == [int(np.random.default_rng(seed).integers(4)) for seed in range(10)]
    assert len(set(drawn)) > 1


def test_classification_summary_counts_are_plain_ints_for_json() -> None:
    # LCL called LCR (wrong direction), LK called LCL (FP), LCR called LK at 1.2 s: critical
    # only with a critical TTLC of 1.2 s or more.
    y = np.array([0, 1, 2, 2])
    proba = np.array([[0.1, 0.2, 0.7], [0.6, 0.3, 0.1], [0.2, 0.5, 0.3], [0.1, 0.1, 0.8]])
    ttlc = np.array([0.3, 6.0, 1.2, 2.5])
    out = classification_summary(y, proba, ttlc, EvaluateConfig(critical_ttlc_s=1.2))
    assert out["confusion"] == [[0, 0, 1], [1, 0, 0], [0, 1, 1]]
    assert all(type(value) is int for row in out["confusion"] for value in row)
    assert out["multiclass"]["accuracy"] == 0.25
    assert out["adopted"] == pytest.approx({
        "precision": 0.5, "recall": 0.5, "f1": 0.5, "accuracy": 0.25,
        "tp": 1, "fp": 1, "fn_critical": 1, "wrong_direction": 1})
    lenient = classification_summary(y, proba, ttlc, EvaluateConfig(critical_ttlc_s=1.0))
    assert lenient["adopted"]["fn_critical"] == 0
    assert lenient["adopted"]["recall"] == 1.0


def _vehicle_bootstrap(statistic, vehicles: np.ndarray, n_resamples: int, level: float,
                       seed: int) -> tuple[float, float]:
    """Percentile interval of ``statistic(weights)``, drawing whole vehicles with replacement
    from ``default_rng(seed)``: ``n_vehicles`` integers per resample."""
    _, vehicle_of = np.unique(vehicles, return_inverse=True)
    n_vehicles = vehicle_of.max() + 1
    rng = np.random.default_rng(seed)
    values = []
    for _ in range(n_resamples):
        drawn = np.bincount(rng.integers(0, n_vehicles, n_vehicles), minlength=n_vehicles)
        values.append(statistic(drawn[vehicle_of].astype(float)))
    low, high = np.quantile(values, [(1 - level) / 2, (1 + level) / 2])
    return float(low), float(high)


def test_bootstrap_summary_resamples_vehicles_for_accuracy_and_adopted_f1() -> None:
    y, member_proba, ttlc, groups = _scene(5)
    proba = member_proba[0]
    pred = proba.argmax(axis=1)
    settings = EvaluateConfig(critical_ttlc_s=2.5, bootstrap_resamples=25, bootstrap_level=0.7)
    is_lc = y != 1

    def accuracy(w: np.ndarray) -> float:
        return float(np.sum(w * (pred == y)) / np.sum(w))

    def adopted_f1(w: np.ndarray) -> float:
        tp = np.sum(w * (is_lc & (pred == y)))
        fp = np.sum(w * (~is_lc & (pred != 1)))
        fn = np.sum(w * (is_lc & (pred == 1) & (ttlc <= 2.5)))
        precision, recall = tp / (tp + fp), tp / (tp + fn)
        return float(2 * precision * recall / (precision + recall))

    out = bootstrap_summary(y, proba, ttlc, groups, settings, seed=11)
    assert set(out) == {"accuracy", "adopted_f1"}
    for name, statistic, seed in (("accuracy", accuracy, 11), ("adopted_f1", adopted_f1, 12)):
        low, high = _vehicle_bootstrap(statistic, groups, 25, 0.7, seed)
        assert out[name] == pytest.approx(
            {"low": low, "high": high, "level": 0.7, "n_resamples": 25}), name
        assert low < high
    # The adopted F1 of the whole test set lies inside its interval.
    assert out["adopted_f1"]["low"] <= adopted_f1(np.ones(len(y))) <= out["adopted_f1"]["high"]


@dataclass(frozen=True)
class _Windows:
    """The parts of a window set that the event measures read."""

    vehicles: np.ndarray
    labels: np.ndarray
    ttlc: np.ndarray
    keys: np.ndarray

    def event_keys(self) -> np.ndarray:
        return self.keys


def test_lane_change_event_measures_hand_computed_with_vehicle_bootstrap() -> None:
    # One event per vehicle (one window per 0.1 s of TTLC) plus two LK windows:
    #   a  LCL  TTLC 0.1-0.4, wrong only at 0.3 -> first flag 0.4, lead 0.2
    #   b  LCR  TTLC 0.1-0.3, all right         -> first flag 0.3, lead 0.3
    #   c  LCL  TTLC 0.1-0.5, right only at 0.3 -> first flag 0.3, lead 0
    #   d  LCR  TTLC 0.1-0.2, both called LK    -> first flag 0,   lead 0
    #   e  LCR  TTLC 0.1-0.6, all right         -> first flag 0.6, lead 0.6
    events = {"a": (0, [0, 0, 2, 0]), "b": (2, [2, 2, 2]), "c": (0, [1, 1, 0, 1, 1]),
              "d": (2, [1, 1]), "e": (2, [2] * 6)}
    vehicles, labels, ttlc, keys, y_pred = [], [], [], [], []
    for vehicle, (label, predicted) in events.items():
        for k, p in enumerate(predicted):
            vehicles.append(vehicle)
            labels.append(label)
            ttlc.append(round(0.1 * (k + 1), 1))
            keys.append(f"{vehicle}@100")
            y_pred.append(p)
    vehicles += ["f", "f"]
    labels += [1, 1]
    ttlc += [6.0, 6.0]
    keys += ["", ""]
    y_pred += [0, 1]
    windows = _Windows(np.array(vehicles), np.array(labels), np.array(ttlc), np.array(keys))
    settings = EvaluateConfig(bootstrap_resamples=40, bootstrap_level=0.9)
    out = lane_change_event_measures(windows, np.array(y_pred), settings, (0.2, 0.4), seed=5)

    # The summary rounds to four decimals.
    assert out["n_events"] == 5
    assert out["n_observed_ttlc_ge"] == {"0.2s": 5, "0.4s": 3}
    assert out["flagged"] == pytest.approx({"ttlc_ge_0.2s": 4 / 5, "ttlc_ge_0.4s": 0.6667})
    assert out["median_lead_s"] == pytest.approx(0.2)
    assert out["median_lead_s_observed_ttlc_ge"] == pytest.approx({"0.2s": 0.2, "0.4s": 0.2})
    assert out["mean_lead_s"] == pytest.approx(1.1 / 5)
    assert out["by_class"]["LCL"] == pytest.approx({
        "n_events": 2, "median_lead_s": 0.1, "flagged_ttlc_ge_0.2s": 1.0,
        "flagged_ttlc_ge_0.4s": 0.5})
    assert out["by_class"]["LCR"] == pytest.approx({
        "n_events": 3, "median_lead_s": 0.3, "flagged_ttlc_ge_0.2s": 0.6667,
        "flagged_ttlc_ge_0.4s": 1.0})

    # Per event, in vehicle order a-e; the bootstrap draws vehicles from seed + 3 (median
    # lead) and seed + 4, seed + 5 (flagged shares at 0.2 s and 0.4 s).
    lead = np.array([0.2, 0.3, 0.0, 0.0, 0.6])
    first_flag = np.array([0.4, 0.3, 0.3, 0.0, 0.6])
    observed = np.array([0.4, 0.3, 0.5, 0.2, 0.6])
    event_vehicles = np.array(list(events))

    def median_lead(w: np.ndarray) -> float:
        return float(np.median(np.repeat(lead, w.astype(int))))

    def flagged(threshold: float):
        def share(w: np.ndarray) -> float:
            eligible = observed >= threshold - 1e-9
            total = np.sum(w[eligible])
            hit = np.sum(w[eligible & (first_flag >= threshold - 1e-9)])
            return float(hit / total) if total else 0.0
        return share

    expected = {"median_lead_s": (median_lead, 8), "flagged_ttlc_ge_0.2s": (flagged(0.2), 9),
                "flagged_ttlc_ge_0.4s": (flagged(0.4), 10)}
    assert set(out["bootstrap"]) == set(expected)
    for name, (statistic, seed) in expected.items():
        low, high = _vehicle_bootstrap(statistic, event_vehicles, 40, 0.9, seed)
        assert out["bootstrap"][name] == pytest.approx(
            {"low": low, "high": high, "level": 0.9, "n_resamples": 40}), name
