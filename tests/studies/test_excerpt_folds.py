"""``studies/excerpt_folds.py``: leave-one-excerpt-out figures, paired by seed, and the rule."""

from __future__ import annotations

import numpy as np
import pytest

from tests.studies.loader import load_study

LCL, LK, LCR = 0, 1, 2


@pytest.fixture(scope="module")
def study():
    return load_study("excerpt_folds")


def test_figures_by_hand(study):
    labels = np.array([LCL, LCL, LK, LK, LK, LK, LCR])
    predicted = np.array([LCL, LK, LK, LCR, LK, LK, LCR])
    got = study.figures(labels, predicted)
    assert got["recall_LCL"] == 0.5
    assert got["recall_LK"] == 0.75
    assert got["recall_LCR"] == 1.0
    assert got["macro_recall"] == pytest.approx((0.5 + 0.75 + 1.0) / 3)
    assert got["lk_false_alarm_rate"] == pytest.approx(0.25)
    # a class without windows is left out of the mean, not counted as 0
    no_lcr = study.figures(labels[:6], predicted[:6])
    assert no_lcr["recall_LCR"] is None
    assert no_lcr["macro_recall"] == pytest.approx((0.5 + 0.75) / 2)


def test_folds_pair_by_seed_and_leave_one_excerpt_out(study):
    # excerpt 1: one LCR, one LK; excerpt 2: one LCR, one LK; excerpt 3: one LCR, one LCL
    labels = np.array([LCR, LK, LCR, LK, LCR, LCL])
    excerpt = np.array([1, 1, 2, 2, 3, 3])
    before = np.array([[LCR, LK, LK, LK, LK, LCL],      # seed a
                       [LK, LK, LK, LK, LK, LCL]])      # seed b
    after = np.array([[LCR, LK, LCR, LK, LK, LCL],      # +1 LCR hit in excerpt 2
                      [LK, LK, LCR, LK, LCR, LCL]])     # +2 LCR hits, excerpts 2 and 3
    table = study.fold_table(labels, excerpt, before, after)
    lcr = table["pooled"]["recall_LCR"]
    assert lcr["per_seed"] == pytest.approx([1 / 3, 2 / 3])
    assert lcr["baseline"] == pytest.approx((1 / 3 + 0) / 2)
    # fold "without excerpt 2": LCR windows of excerpts 1 and 3 only
    without_2 = table["folds"]["2"]["recall_LCR"]
    assert without_2["per_seed"] == pytest.approx([0.0, 0.5])
    # held out excerpt 3 has no LK: its LK recall is absent in both, so no difference
    assert table["held_out"]["3"]["recall_LK"]["per_seed"] == []
    assert table["held_out"]["3"]["class_counts"] == {"LCL": 1, "LK": 0, "LCR": 1}
    decision = table["decision"]
    assert decision["folds_lcr_recall_not_lower"] == 3
    assert decision["pooled_macro_recall_gain"] > 0
    assert decision["adopt"] is True


def test_a_change_that_hurts_lcr_in_most_folds_is_not_adopted(study):
    labels = np.array([LCR, LK, LCR, LK, LCR, LK])
    excerpt = np.array([1, 1, 2, 2, 3, 3])
    before = np.array([[LCR, LCR, LCR, LCR, LCR, LCR]])
    # every LK right now, but two of three LCR windows lost: macro recall goes up, LCR down
    after = np.array([[LCR, LK, LK, LK, LK, LK]])
    table = study.fold_table(labels, excerpt, before, after)
    assert table["pooled"]["macro_recall"]["difference"] == pytest.approx(
        (1 / 3 + 1) / 2 - (1 + 0) / 2)
    assert table["decision"]["folds_lcr_recall_not_lower"] == 0
    assert table["decision"]["adopt"] is False


def test_excerpts_from_the_windows_vehicle_keys(study):
    keys = np.array(["us101/excerpt/2022", "us101/excerpt/2999", "us101/excerpt/29001", "16007"])
    assert study.excerpt_of(keys, 1000).tolist() == [2, 2, 29, 16]
