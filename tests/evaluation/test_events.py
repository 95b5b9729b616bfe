"""Lane-change event measures, against values worked out by hand."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.evaluation.events import (
    event_bootstrap,
    event_outcomes,
    event_summary,
    flagged_share,
    weighted_median,
)

# Three events and some LK windows, in shuffled order. Predictions in ascending TTLC:
#   A (vehicle v1, LCL): TTLC 0.1..0.5 -> L L K K K      lead 0.2, first flag 0.2, observed 0.5
#   B (vehicle v2, LCR): TTLC 0.1..1.2 -> all R          lead 1.2, first flag 1.2, observed 1.2
#   C (vehicle v2, LCR): TTLC 0.5, 1, 2, 3 -> L R R K    lead 0.0, first flag 2.0, observed 3.0
_WINDOWS = (
    [("A", "v1", LCL, t, p) for t, p in zip((0.1, 0.2, 0.3, 0.4, 0.5),
                                             (LCL, LCL, LK, LK, LK), strict=True)]
    + [("B", "v2", LCR, round(0.1 * k, 1), LCR) for k in range(1, 13)]
    + [("C", "v2", LCR, t, p) for t, p in zip((0.5, 1.0, 2.0, 3.0), (LCL, LCR, LCR, LK),
                                               strict=True)]
    + [("", "v3", LK, 6.0, LCL), ("", "v1", LK, 6.0, LK)]
)


def _outcomes():
    rows = list(_WINDOWS)
    np.random.default_rng(3).shuffle(rows)
    keys, vehicles, labels, ttlc, predicted = (np.array(c) for c in zip(*rows, strict=True))
    return event_outcomes(keys, vehicles, labels.astype(int), predicted.astype(int),
                          ttlc.astype(np.float32))


def test_event_outcomes_by_hand() -> None:
    out = _outcomes()
    assert out.event.tolist() == ["A", "B", "C"]
    assert out.vehicle.tolist() == ["v1", "v2", "v2"]
    assert out.label.tolist() == [LCL, LCR, LCR]
    assert out.n_windows.tolist() == [5, 12, 4]
    np.testing.assert_allclose(out.lead_s, [0.2, 1.2, 0.0])
    np.testing.assert_allclose(out.first_flag_s, [0.2, 1.2, 2.0])
    np.testing.assert_allclose(out.observed_s, [0.5, 1.2, 3.0])


def test_flagged_share_counts_only_events_observed_that_early() -> None:
    out = _outcomes()
    assert flagged_share(out, 0.5) == pytest.approx(2 / 3)  # A first flagged at 0.2 only
    assert flagged_share(out, 1.0) == 1.0  # B and C eligible, both flagged by then
    assert flagged_share(out, 3.0) == 0.0  # C eligible, first flag 2.0 s
    assert np.isnan(flagged_share(out, 3.5))
    # Weights are multiplicities: A twice, C three times at 0.5 s -> (0 + 1 + 3) / 6.
    assert flagged_share(out, 0.5, np.array([2.0, 1.0, 3.0])) == pytest.approx(4 / 6)


@pytest.mark.parametrize("values, weights, expected", [
    ([0.2, 1.2, 0.0], None, 0.2),
    ([0.2, 1.2, 0.0], [2, 1, 1], 0.2),        # 0, .2, .2, 1.2
    ([0.2, 1.2, 0.0], [1, 1, 3], 0.0),        # 0, 0, 0, .2, 1.2
    ([0.2, 1.2, 0.0], [0, 1, 1], 0.6),        # 0, 1.2
    ([1.0, 2.0, 3.0, 4.0], None, 2.5),
])
def test_weighted_median_equals_the_median_of_the_expanded_sample(values, weights,
                                                                 expected) -> None:
    assert weighted_median(np.array(values), weights) == pytest.approx(expected)
    w = np.ones(len(values), dtype=int) if weights is None else np.array(weights)
    assert expected == pytest.approx(np.median(np.repeat(values, w)))


def test_event_summary_by_hand() -> None:
    summary = event_summary(_outcomes(), (1.0, 2.0, 3.0))
    assert summary["n_events"] == 3
    assert summary["n_observed_ttlc_ge"] == {"1s": 2, "2s": 1, "3s": 1}
    assert summary["flagged"] == {"ttlc_ge_1s": 1.0, "ttlc_ge_2s": 1.0, "ttlc_ge_3s": 0.0}
    assert summary["median_lead_s"] == 0.2
    assert summary["median_lead_s_observed_ttlc_ge"] == {"1s": 0.6, "2s": 0.0, "3s": 0.0}
    # Observed 0.5, 1.2, 3.0 s: a predictor right at every window leads by 1.2 s at the median.
    assert summary["median_observed_s"] == 1.2
    assert summary["median_observed_s"] >= summary["median_lead_s"]
    assert summary["mean_lead_s"] == pytest.approx(round(1.4 / 3, 4))
    assert summary["by_class"]["LCL"]["n_events"] == 1
    assert summary["by_class"]["LCL"]["median_lead_s"] == 0.2
    assert summary["by_class"]["LCL"]["flagged_ttlc_ge_1s"] is None  # A never seen at 1 s
    assert summary["by_class"]["LCR"]["median_lead_s"] == 0.6


def test_bootstrap_resamples_vehicles_not_events() -> None:
    out = _outcomes()
    # B and C share vehicle v2: a resample holds both or neither. With A alone (v1) the median
    # lead is 0.2; with v2 alone (0.0, 1.2) it is 0.6; mixes give 0.0-0.6. An event-level
    # bootstrap could draw C alone (0.0) three times.
    single = event_bootstrap(out, (1.0,), n_resamples=400, level=0.95, seed=1)
    assert set(single) == {"median_lead_s", "flagged_ttlc_ge_1s"}
    one_vehicle = type(out)(*(getattr(out, f)[1:] for f in (
        "event", "vehicle", "label", "n_windows", "first_flag_s", "lead_s", "observed_s")))
    degenerate = event_bootstrap(one_vehicle, (1.0,), n_resamples=200, level=0.95, seed=1)
    assert degenerate["median_lead_s"]["low"] == degenerate["median_lead_s"]["high"] == 0.6
    assert degenerate["flagged_ttlc_ge_1s"]["low"] == 1.0


def _one_event_per_vehicle(observed: list[float], first_flag: list[float]):
    n = len(observed)
    from laneintent.evaluation.events import EventOutcomes
    return EventOutcomes(event=np.arange(n), vehicle=np.array([f"v{i}" for i in range(n)]),
                         label=np.full(n, LCL), n_windows=np.ones(n, dtype=int),
                         first_flag_s=np.array(first_flag, dtype=float),
                         lead_s=np.array(first_flag, dtype=float),
                         observed_s=np.array(observed, dtype=float))


def test_weighted_median_of_zero_weights_only_is_nan() -> None:
    # Zero multiplicities drop their values; with none left there is no median.
    assert np.isnan(weighted_median(np.array([1.0, 2.0]), np.array([0.0, 0.0])))
    assert weighted_median(np.array([1.0, 5.0, 9.0]), np.array([0.0, 1.0, 1.0])) == 7.0


def test_event_summary_of_no_events_is_empty_without_warnings() -> None:
    import warnings

    empty = _one_event_per_vehicle([], [])
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no "mean of empty slice" on the way
        summary = event_summary(empty)
    assert summary["n_events"] == 0
    assert summary["mean_lead_s"] is None and summary["median_lead_s"] is None


def test_event_bootstrap_of_one_event_and_of_none() -> None:
    assert event_bootstrap(_one_event_per_vehicle([], []), (1.0,), n_resamples=10, level=0.9,
                           seed=0) == {}
    one = event_bootstrap(_one_event_per_vehicle([2.0], [1.5]), (1.0,), n_resamples=10,
                          level=0.9, seed=0)
    # One vehicle: every resample is the sample itself.
    assert one["median_lead_s"]["low"] == one["median_lead_s"]["high"] == 1.5
    assert one["flagged_ttlc_ge_1s"]["low"] == one["flagged_ttlc_ge_1s"]["high"] == 1.0


def test_a_resample_without_an_eligible_event_counts_as_nothing_flagged() -> None:
    # v0's change is observed from 2 s and flagged by then; v1's only from 0.5 s. A resample
    # that draws v1 twice has no event eligible at 2 s: it counts 0, not nan, not 1. Such
    # resamples are a quarter of all, so the 2.5 % quantile is 0 and the 97.5 % one is 1.
    out = _one_event_per_vehicle([2.0, 0.5], [2.0, 0.5])
    got = event_bootstrap(out, (2.0,), n_resamples=400, level=0.95, seed=1)
    assert got["flagged_ttlc_ge_2s"]["low"] == 0.0 and got["flagged_ttlc_ge_2s"]["high"] == 1.0


def test_each_threshold_draws_its_own_resamples_from_the_seed() -> None:
    # The median lead uses seed, threshold k (in order) seed + 1 + k: one seed fans out.
    from laneintent.evaluation.metrics import bootstrap_interval

    out = _one_event_per_vehicle([0.5, 1.0, 2.0, 3.0, 1.5, 2.5], [0.2, 1.0, 0.0, 3.0, 1.5, 1.0])
    thresholds = (1.0, 2.0, 3.0)
    got = event_bootstrap(out, thresholds, n_resamples=50, level=0.8, seed=7)
    for k, t in enumerate(thresholds):
        expected = bootstrap_interval(
            lambda w, t=t: (lambda v: 0.0 if np.isnan(v) else v)(flagged_share(out, t, w)),
            out.vehicle, n_resamples=50, level=0.8, seed=7 + 1 + k)
        assert got[f"flagged_ttlc_ge_{t:g}s"] == expected
    assert got["median_lead_s"] == bootstrap_interval(
        lambda w: weighted_median(out.lead_s, w), out.vehicle, n_resamples=50, level=0.8,
        seed=7)


def test_event_outcomes_of_lane_keeping_only_are_empty() -> None:
    out = event_outcomes(np.array(["", ""]), np.array(["v1", "v2"]), np.array([LK, LK]),
                         np.array([LCL, LK]), np.array([6.0, 6.0], dtype=np.float32))
    assert len(out) == 0 and out.n_windows.tolist() == [] and out.vehicle.tolist() == []
    assert event_summary(out)["n_events"] == 0
