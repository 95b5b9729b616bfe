"""The operating stage's library: the vehicle split, the choice rule, window-level figures and
the calibration under priors, on hand-made inputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.errors import DataError
from laneintent.evaluation.operating import WindowStream, chosen_point
from laneintent.experiments.operating_point import (
    calibration,
    choose_point,
    split_vehicles,
    window_level,
)
from laneintent.models.prior import prior_corrected

KEYS = [f"us101/rec/{i}" for i in range(10)]


def test_the_split_draws_the_share_in_two_disjoint_seeded_halves() -> None:
    tuning, report = split_vehicles(KEYS, 0.6, seed=0)
    assert (len(tuning), len(report)) == (3, 3)
    assert not set(tuning) & set(report)
    assert set(tuning) | set(report) <= set(KEYS)
    assert list(tuning) == sorted(tuning) and list(report) == sorted(report)
    # Deterministic, and independent of the keys' order.
    again = split_vehicles(list(reversed(KEYS)), 0.6, seed=0)
    assert [list(h) for h in again] == [list(tuning), list(report)]
    # Another seed draws other vehicles (these two seeds do; checked once by hand).
    other = split_vehicles(KEYS, 0.6, seed=1)
    assert [list(h) for h in other] != [list(tuning), list(report)]


def test_the_split_takes_every_vehicle_at_share_one_and_at_least_two() -> None:
    tuning, report = split_vehicles(KEYS[:5], 1.0, seed=3)
    assert sorted([*tuning, *report]) == KEYS[:5]
    assert (len(tuning), len(report)) == (3, 2)  # the odd vehicle goes to tuning
    tuning, report = split_vehicles(KEYS, 0.01, seed=0)
    assert (len(tuning), len(report)) == (1, 1)
    with pytest.raises(DataError, match="1 test vehicle"):
        split_vehicles(KEYS[:1], 1.0, seed=0)


def _point(threshold: float, k: int, fa: float | None, share: float | None) -> dict:
    return {"threshold": threshold, "consecutive_steps": k,
            "false_alarms_per_vehicle_hour": fa, "announced_lead_ge": {"1s": share, "2s": None}}


def test_the_choice_is_the_best_share_within_the_target() -> None:
    points = [_point(0.5, 1, 300.0, 0.97), _point(0.9, 1, 9.0, 0.20), _point(0.92, 1, 4.0, 0.20),
              _point(0.93, 3, 10.0, 0.25), _point(0.94, 3, 2.0, 0.05)]
    chosen, reached = choose_point(points, max_false_alarms_per_vehicle_hour=10.0, lead_s=1.0)
    assert reached and (chosen["threshold"], chosen["consecutive_steps"]) == (0.93, 3)
    # Equal shares: the fewer false alarms.
    chosen, _ = choose_point(points[:3], max_false_alarms_per_vehicle_hour=10.0, lead_s=1.0)
    assert chosen["threshold"] == 0.92


def test_out_of_reach_the_choice_is_the_fewest_false_alarms_and_says_so() -> None:
    points = [_point(0.5, 1, 300.0, 0.97), _point(0.9, 3, 30.0, 0.40), _point(0.9, 5, 30.0, 0.45),
              _point(0.8, 5, None, None)]
    chosen, reached = choose_point(points, max_false_alarms_per_vehicle_hour=10.0, lead_s=1.0)
    assert not reached
    assert (chosen["threshold"], chosen["consecutive_steps"]) == (0.9, 5)
    with pytest.raises(DataError):
        choose_point(points[3:], max_false_alarms_per_vehicle_hour=10.0, lead_s=1.0)


def test_window_level_figures_of_a_hand_stream() -> None:
    # Vehicle 0 keeps its lane for frames 1-6; its left probability is high at frames 2-4, so
    # at 0.5 for 2 steps it is announced at frames 3 and 4: 2 of the 6 LK windows.
    # Vehicle 1 crosses left at frame 6 (windows at frames 1-5, TTLC 0.5 ... 0.1 s); high from
    # frame 2, announced from frame 3: lead (6 - 3) * 0.1 = 0.3 s.
    keep = [0.1, 0.8, 0.9, 0.7, 0.2, 0.1]
    change = [0.1, 0.9, 0.9, 0.9, 0.9]
    proba = np.array([[p, 1 - p, 0.0] for p in keep + change])
    stream = WindowStream(
        vehicle=np.array(["a"] * 6 + ["b"] * 5), frame=np.r_[1:7, 1:6],
        label=np.array([LK] * 6 + [LCL] * 5),
        ttlc=np.r_[np.zeros(6), (6 - np.arange(1, 6)) * 0.1], proba=proba)
    figures = window_level(stream, 0.5, 2, horizon_frames=40)
    assert figures["lk_windows_announced_share"] == pytest.approx(2 / 6, abs=1e-5)
    assert figures["mean_lead_s_announced"] == pytest.approx(0.3)
    none = window_level(stream, 0.95, 1, horizon_frames=40)
    assert none == {"lk_windows_announced_share": 0.0, "mean_lead_s_announced": None}


class _Ensemble:
    """What :func:`calibration` reads of a fitted ensemble."""

    training_prior_ = np.array([1 / 3, 1 / 3, 1 / 3])
    data_prior_ = np.array([0.1, 0.8, 0.1])

    def correct(self, proba: np.ndarray, prior: object) -> np.ndarray:
        if isinstance(prior, str):
            if prior == "balanced":
                return proba
            prior = self.data_prior_
        return prior_corrected(proba, self.training_prior_, np.asarray(prior))


class _Predictor:
    ensemble = _Ensemble()


def test_calibration_under_the_priors_on_a_hand_example() -> None:
    # Confidences 0.85 (right), 0.65 (right), 0.55 (wrong), 0.75 (right), one per bin:
    # ECE = (0.15 + 0.35 + 0.55 + 0.25) / 4 = 0.325 under the balanced prior.
    proba = np.array([[0.85, 0.10, 0.05], [0.20, 0.65, 0.15], [0.55, 0.35, 0.10],
                      [0.10, 0.15, 0.75]])
    label = np.array([LCL, LK, LK, LCR])
    stream = WindowStream(np.arange(4), np.arange(4), label, np.zeros(4), proba)
    result = calibration(stream, _Predictor(), bins=10)
    assert result["priors"]["stream"] == [0.25, 0.5, 0.25]
    assert result["balanced"]["ece"] == pytest.approx(0.325)
    assert result["balanced"]["reliability"]["count"] == [0, 0, 0, 0, 0, 1, 1, 1, 1, 0]
    # Under the stream's shares (x 0.25 / 0.5 / 0.25, renormalised) the third row's LK wins:
    # [0.1375, 0.175, 0.025] / 0.3375, confidence 0.5185, right; the first stays LCL at
    # 0.2125 / (0.2125 + 0.05 + 0.0125) = 0.7727, right; the second LK 0.325 / 0.4125 = 0.7879,
    # right; the fourth LCR 0.1875 / 0.2875 = 0.6522, right. ECE = mean(1 - conf) = 0.31718.
    confidences = [0.2125 / 0.275, 0.325 / 0.4125, 0.175 / 0.3375, 0.1875 / 0.2875]
    assert result["stream"]["ece"] == pytest.approx(np.mean([1 - c for c in confidences]),
                                                    abs=1e-5)


def test_a_stream_without_a_class_has_no_stream_prior() -> None:
    proba = np.array([[0.2, 0.7, 0.1], [0.1, 0.8, 0.1]])
    stream = WindowStream(np.arange(2), np.arange(2), np.array([LK, LK]), np.zeros(2), proba)
    result = calibration(stream, _Predictor(), bins=10)
    assert result["priors"]["stream"] is None and result["stream"] is None
    assert result["data"]["ece"] is not None


def test_chosen_point_reads_the_details_and_names_a_bad_file(tmp_path: Path) -> None:
    path = tmp_path / "operating.json"
    path.write_text(json.dumps({"chosen": {"threshold": 0.925, "consecutive_steps": 5}}))
    assert chosen_point(path) == (0.925, 5)
    with pytest.raises(DataError, match="run the operating stage"):
        chosen_point(tmp_path / "missing.json")
    path.write_text(json.dumps({"chosen": {"threshold": 0.9}}))
    with pytest.raises(DataError, match=r"chosen\.consecutive_steps"):
        chosen_point(path)
    path.write_text(json.dumps({"chosen": {"threshold": 1.5, "consecutive_steps": 5}}))
    with pytest.raises(DataError, match="out of range"):
        chosen_point(path)


@pytest.mark.parametrize(("chosen", "ok"), [
    ({"threshold": 0.0, "consecutive_steps": 1}, False),
    ({"threshold": 1.0, "consecutive_steps": 1}, False),
    ({"threshold": 0.5, "consecutive_steps": 0}, False),
    ({"threshold": 0.001, "consecutive_steps": 1}, True),
    ({"threshold": 0.999, "consecutive_steps": 1}, True),
])
def test_chosen_point_bounds(tmp_path: Path, chosen: dict, ok: bool) -> None:
    path = tmp_path / "operating.json"
    path.write_text(json.dumps({"chosen": chosen}))
    if ok:
        assert chosen_point(path) == (chosen["threshold"], 1)
        return
    with pytest.raises(DataError) as error:
        chosen_point(path)
    assert str(error.value) == (
        f"{path}: chosen point {float(chosen['threshold'])} / {chosen['consecutive_steps']} "
        "out of range (threshold in (0, 1), at least one step)")


def test_chosen_point_messages_name_the_file(tmp_path: Path) -> None:
    missing = tmp_path / "missing.json"
    with pytest.raises(DataError) as error:
        chosen_point(missing)
    assert str(error.value) == f"{missing}: no operating point (run the operating stage)"
    path = tmp_path / "operating.json"
    path.write_text(json.dumps({"chosen": {"threshold": 0.9}}))
    with pytest.raises(DataError) as error:
        chosen_point(path)
    assert str(error.value) == (
        f"{path}: not an operating stage's details file (KeyError: 'consecutive_steps'); "
        "expected chosen.threshold and chosen.consecutive_steps")
