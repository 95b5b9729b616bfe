import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FEATURE_NAMES
from laneintent.experiments.window_slices import (
    V_Y,
    compare_groups,
    compare_slices,
    hit_rates,
    last_step_jump,
    paired_hit_rates,
    window_slices,
)


def windows_with_v_y(rows: list[list[float]]) -> np.ndarray:
    sequences = np.zeros((len(rows), len(rows[0]), len(FEATURE_NAMES)), dtype=np.float32)
    sequences[:, :, V_Y] = rows
    sequences[:, :, FEATURE_NAMES.index("y")] = 9.0  # other features must not count
    return sequences


def test_last_step_jump_against_the_mean_of_the_steps_before() -> None:
    sequences = windows_with_v_y([
        [5.0, 0.1, 0.3, 0.1, 0.3, 0.9],   # last 0.9, the 4 before average 0.2
        [0.0, 0.5, 0.5, 0.5, 0.5, 0.5],   # a steady drift: no jump
        [0.0, 0.0, 0.0, 0.0, 0.0, -0.4],
    ])
    np.testing.assert_allclose(last_step_jump(sequences), [0.7, 0.0, -0.4], atol=1e-6)
    # two steps before: the first window's 0.1 and 0.3
    np.testing.assert_allclose(last_step_jump(sequences, before_steps=2)[0], 0.7, atol=1e-6)
    np.testing.assert_allclose(last_step_jump(sequences, before_steps=5)[0], 0.9 - 1.16,
                               atol=1e-6)


def test_last_step_jump_needs_enough_steps() -> None:
    with pytest.raises(ValueError, match="T > 4"):
        last_step_jump(np.zeros((2, 4, len(FEATURE_NAMES))))


def test_window_slices_by_class_ttlc_and_jump() -> None:
    labels = np.array([LCL, LCR, LCR, LCR, LK, LK])
    ttlc = np.array([0.5, 1.0, 3.5, 4.0, 6.0, 6.0])
    jump = np.array([0.1, -0.3, 0.6, 0.0, -0.5, 0.19])
    slices = window_slices(labels, ttlc, jump)
    assert slices["LCR"].tolist() == [False, True, True, True, False, False]
    assert slices["LCR ttlc 0-1"].sum() == 0          # 1.0 opens the next bin
    assert slices["LCR ttlc 1-2"].tolist() == [False, True, False, False, False, False]
    assert slices["LCR ttlc 3-4"].tolist() == [False, False, True, True, False, False]
    assert slices["LCL ttlc 0-1"].tolist() == [True, False, False, False, False, False]
    assert slices["LCR |jump| 0.2-0.5"].tolist() == [False, True, False, False, False, False]
    assert slices["LCR |jump| >=0.5"].tolist() == [False, False, True, False, False, False]
    assert slices["LK |jump| >=0.5"].tolist() == [False, False, False, False, True, False]
    assert slices["LK |jump| 0-0.2"].tolist() == [False, False, False, False, False, True]
    assert not any(name.startswith("LK ttlc") for name in slices)
    # The top bin by side: +0.6 is toward the right, the LCR window's new lane.
    assert slices["LCR jump toward >=0.5"].tolist() == [False, False, True, False, False, False]
    assert slices["LCR jump back >=0.5"].sum() == 0
    left = window_slices(np.array([LCL, LCL, LCR]), np.array([1.0, 1.0, 1.0]),
                         np.array([-0.7, 0.9, -0.5]))
    assert left["LCL jump toward >=0.5"].tolist() == [True, False, False]
    assert left["LCL jump back >=0.5"].tolist() == [False, True, False]
    assert left["LCR jump back >=0.5"].tolist() == [False, False, True]
    assert not any(name.startswith("LK jump") for name in left)
    # each class's jump slices partition it
    for name in ("LCL", "LK", "LCR"):
        parts = sum(slices[f"{name} |jump| {b}"].astype(int) for b in ("0-0.2", "0.2-0.5", ">=0.5"))
        assert (parts == slices[name]).all()


def test_hit_rates_per_model() -> None:
    labels = np.array([LCR, LCR, LK, LCL])
    predictions = np.array([[LCR, LK, LK, LCL],
                            [LCR, LCR, LCL, LCL]])
    mask = np.array([True, True, True, False])
    np.testing.assert_allclose(hit_rates(labels, predictions, mask), [2 / 3, 2 / 3])
    np.testing.assert_allclose(hit_rates(labels, predictions, labels == LCR), [0.5, 1.0])
    assert np.isnan(hit_rates(labels, predictions, np.zeros(4, dtype=bool))).all()


def test_paired_hit_rates_by_hand() -> None:
    labels = np.array([LCR, LCR, LCR, LCR])
    baseline = np.array([[LCR, LCR, LCR, LK],    # 0.75
                         [LCR, LCR, LK, LK],     # 0.5
                         [LCR, LCR, LCR, LCR]])  # 1.0
    variant = np.array([[LCR, LK, LK, LK],       # 0.25: -0.5
                        [LCR, LCR, LK, LK],      # 0.5: 0
                        [LCR, LCR, LCR, LK]])    # 0.75: -0.25
    result = paired_hit_rates(labels, baseline, variant, np.ones(4, dtype=bool))
    assert result["n_windows"] == 4
    assert result["baseline"] == pytest.approx(0.75)
    assert result["variant"] == pytest.approx(0.5)
    assert result["difference"] == pytest.approx(-0.25)
    # sd of (-0.5, 0, -0.25) is 0.25; t(0.975, 2) = 4.3027
    half = 4.302653 * 0.25 / np.sqrt(3)
    assert result["low"] == pytest.approx(-0.25 - half, abs=1e-4)
    assert result["high"] == pytest.approx(-0.25 + half, abs=1e-4)
    assert result["seeds_lower"] == 2
    assert result["windows_changed"] == pytest.approx(-1.0)


def test_paired_hit_rates_empty_slice_and_shape_mismatch() -> None:
    labels = np.array([LK, LK])
    empty = paired_hit_rates(labels, np.ones((2, 2)), np.ones((2, 2)), np.zeros(2, dtype=bool))
    assert empty["n_windows"] == 0 and empty["difference"] is None
    with pytest.raises(ValueError, match="differ in shape"):
        paired_hit_rates(labels, np.ones((2, 2)), np.ones((3, 2)), np.ones(2, dtype=bool))


def test_compare_slices_and_groups() -> None:
    labels = np.array([LCR, LCR, LCR, LK, LK])
    groups = np.array(["a", "a", "b", "v1", "v2"])
    baseline = np.array([[LCR, LCR, LCR, LK, LCL],
                         [LCR, LCR, LCR, LK, LK]])
    variant = np.array([[LK, LK, LCR, LK, LK],
                        [LCR, LK, LCR, LK, LK]])
    slices = {"LCR": labels == LCR, "LK": labels == LK}
    table = compare_slices(labels, baseline, variant, slices)
    # LCR: 1.0 -> 1/3 and 2/3, windows_changed -0.5 * 3
    assert table["LCR"]["difference"] == pytest.approx(-0.5)
    assert table["LCR"]["windows_changed"] == pytest.approx(-1.5)
    # LK: 0.5 -> 1.0 on seed 0, 1.0 -> 1.0 on seed 1
    assert table["LK"]["difference"] == pytest.approx(0.25)
    rows = compare_groups(groups, labels, baseline, variant, labels == LCR)
    assert [row["group"] for row in rows] == ["a", "b"]   # the loss first
    assert rows[0]["n_windows"] == 2 and rows[0]["windows_changed"] == pytest.approx(-1.5)
    assert rows[1]["windows_changed"] == 0.0
    lk_rows = compare_groups(groups, labels, baseline, variant, labels == LK)
    assert [row["group"] for row in lk_rows] == ["v1", "v2"]
    assert lk_rows[1]["baseline"] == pytest.approx(0.5) and lk_rows[1]["variant"] == 1.0
