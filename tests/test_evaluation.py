import numpy as np
import pytest

from laneintent.evaluation import EvaluateConfig, ensemble_proba, evaluate_members
from laneintent.metrics import multiclass_metrics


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
