"""The claims document: per-seed values, intervals, verdicts and the paper's figures."""

from __future__ import annotations

import json

import pytest

from laneintent.experiments import claims
from tests.experiments.test_claims import (
    ACC_GAIN,
    BETA20_GAIN,
    LK_GAIN,
    SEEDS,
    expected_interval,
    metric_files,
    seed_runs,
)


def test_means_intervals_and_verdicts_across_seeds() -> None:
    doc = claims.compute_claims(claims.select_runs(seed_runs()))
    assert doc["n_seeds"] == 4
    assert doc["seeds"] == SEEDS
    for key, values, verdict in [("a_mcbe5_vs_1_accuracy", ACC_GAIN, "holds"),
                                 ("a_mcbe5_vs_1_lk_precision", LK_GAIN, "contradicted"),
                                 ("a_mcbe20_vs_5_accuracy", BETA20_GAIN, "not shown")]:
        entry = doc[key]
        mean, low, high = expected_interval(values)
        assert entry["values"] == pytest.approx(values, abs=1e-12)
        assert entry["seeds"] == SEEDS
        assert entry["mean"] == pytest.approx(mean, abs=1e-12)
        assert entry["ci_low"] == pytest.approx(low, abs=1e-12)
        assert entry["ci_high"] == pytest.approx(high, abs=1e-12)
        assert entry["verdict"] == verdict
        assert entry["expected"] == "> 0"
    assert doc["a_mcbe5_vs_1_accuracy"]["paper"] == pytest.approx(0.833 - 0.819)
    assert doc["a_mcbe5_vs_1_lk_precision"]["paper"] is None
    assert "not given" in doc["a_mcbe5_vs_1_lk_precision"]["paper_note"]
    assert "imbalance.json" in doc["a_mcbe20_vs_5_accuracy"]["source"]
    assert "evaluate.json" in doc["a_mcbe5_vs_1_accuracy"]["source"]

    # (b): mean over LCL and LCR of MCBE (5) minus no-balancing recall.
    lc_gain = [((0.85 + 0.01 * i - 0.42) + (0.70 - 0.03)) / 2 for i in range(4)]
    assert doc["b_balancing_lc_recall_gain"]["values"] == pytest.approx(lc_gain)
    assert doc["b_balancing_lc_recall_gain"]["verdict"] == "holds"
    reference = doc["b_balancing_lc_recall_gain"]["reference"]
    assert reference["no_balancing_recall"]["LCR"]["mean"] == pytest.approx(0.03)
    assert reference["paper_cs_lstm_recall"] == {"LCL": 0.598, "LCR": 0.431}

    # (c): one direction holds, the other is contradicted -> the combined claim holds.
    assert doc["c_static_us101_to_i80"]["values"] == pytest.approx(
        [0.02 + 0.001 * i for i in range(4)])
    assert doc["c_static_us101_to_i80"]["verdict"] == "holds"
    assert doc["c_static_i80_to_us101"]["verdict"] == "contradicted"
    assert doc["c_static_i80_to_us101"]["paper"] == pytest.approx(0.738 - 0.758)
    assert doc["combined"]["c_static_features_either_direction"]["verdict"] == "holds"

    # (d): the curve falls monotonically with TTLC over its non-null bins -> rho = -1.
    spearman = doc["d_lc_probability_vs_ttlc_spearman"]
    assert spearman["values"] == pytest.approx([-1.0] * 4)
    assert spearman["expected"] == "< 0"
    assert spearman["verdict"] == "holds"
    gain = [0.5, 0.6, 0.5, 0.6]
    mean, low, high = expected_interval(gain)
    detection = doc["d_ensemble_detection_gain_s"]
    assert detection["values"] == pytest.approx(gain)
    assert (detection["mean"], detection["ci_low"], detection["ci_high"]) == pytest.approx(
        (mean, low, high))
    assert detection["paper"] == 0.5
    # The uncapped measures, from the curves: ensemble [0.9, 0.8, None, 0.6, 0.5, 0.4] against
    # the member's 0.5 in every bin, 0.1 s bins: area 0.1 x (0.4 + 0.3 + 0.1 + 0 - 0.1).
    area = doc["d_ensemble_detection_area"]
    assert area["values"] == pytest.approx([0.07] * 4)
    assert (area["unit"], area["expected"], area["paper"]) == ("probability·s", "> 0", None)
    assert area["verdict"] == "holds"
    # >= 0.8 from TTLC 0.2 s (0.3 is empty, 0.4 falls to 0.6) against never for the member.
    high = doc["d_ensemble_detection_gain_at_80_s"]
    assert high["values"] == pytest.approx([0.2] * 4)
    assert high["paper"] == 0.5
    json.dumps(doc, allow_nan=False)  # no NaN reaches the JSON file


def test_the_uncapped_detection_measures_need_the_members_curve() -> None:
    files = metric_files()
    files["evaluate"]["detection"]["member"]["ttlc_s"] = [0.1, 0.2]
    files["evaluate"]["detection"]["member"]["mean"] = [0.5, 0.5]
    with pytest.raises(claims.ClaimInputError, match="member's and the ensemble's ttlc_s"):
        claims.extract_inputs(claims.Run(label="r", seed=0, metrics=files))
    files = metric_files()
    files["evaluate"]["detection"]["member"]["mean"] = [None] * 6
    doc = claims.compute_claims(claims.select_runs(
        [claims.Run(label=f"r{s}", seed=s, metrics=files) for s in (0, 1)]))
    assert doc["d_ensemble_detection_area"]["values"] == [None, None]
    assert "no TTLC bin filled in both curves" in doc["d_ensemble_detection_area"]["note"]


def test_one_seed_has_no_interval_and_shows_nothing() -> None:
    run = claims.Run(label="only", seed=7, metrics=metric_files())
    doc = claims.compute_claims(claims.select_runs([run]))
    entry = doc["a_mcbe5_vs_1_accuracy"]
    assert doc["n_seeds"] == 1
    assert entry["values"] == pytest.approx([0.01])
    assert entry["mean"] == pytest.approx(0.01)
    assert entry["ci_low"] is None and entry["ci_high"] is None
    assert entry["verdict"] == "not shown"
    assert "one seed" in entry["note"]
    markdown = claims.render_markdown(doc)
    assert "| (a) MCBE β = 5 beats β = 1: accuracy | > 0 | +0.010 | +0.010 | – | not shown |" \
        in markdown


def test_the_paper_figures_and_the_level_of_every_claim() -> None:
    # The paper's Table III (generalization) and Table II (ensemble size), as published:
    # US-101 -> I-80 0.743 -> 0.765 with static features, I-80 -> US-101 0.758 -> 0.738;
    # accuracy 0.833 -> 0.834 from 5 to 20 members.
    doc = claims.compute_claims(claims.select_runs(seed_runs()))
    assert doc["c_static_us101_to_i80"]["paper"] == pytest.approx(0.022, abs=1e-9)
    assert doc["c_static_i80_to_us101"]["paper"] == pytest.approx(-0.020, abs=1e-9)
    assert doc["a_mcbe20_vs_5_accuracy"]["paper"] == pytest.approx(0.001, abs=1e-9)
    assert "0.833 → 0.834" in doc["a_mcbe20_vs_5_accuracy"]["paper_note"]
    entries = [v for v in doc.values() if isinstance(v, dict) and "verdict" in v
               and "values" in v]
    assert len(entries) >= 10
    assert all(entry["level"] == 0.95 for entry in entries)
