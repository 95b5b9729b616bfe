"""Cue reliance: the feature groups, their removal and the balanced figures."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.labels import LCL, LCR, LK
from laneintent.data.schema import FEATURE_NAMES, N_FEATURES, N_STATIC_FEATURES
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.cues import (
    FEATURE_GROUPS,
    FeatureGroup,
    balanced_figures,
    without_group,
)


def _windows(n: int = 6, steps: int = 20) -> WindowSet:
    rng = np.random.default_rng(0)
    return WindowSet(
        sequences=rng.normal(size=(n, steps, N_FEATURES)).astype(np.float32),
        static=rng.integers(0, 2, size=(n, N_STATIC_FEATURES)).astype(np.int8),
        labels=np.arange(n) % 3, ttlc=np.full(n, 1.0, dtype=np.float32),
        vehicles=np.arange(n), sites=np.zeros(n, dtype=np.int8))


def test_groups_name_the_features_they_claim() -> None:
    names = {name: group.names() for name, group in FEATURE_GROUPS.items()}
    assert names["tv_speed"] == {"sequential": ["v_x"], "static": []}
    assert names["tv_lateral"]["sequential"] == ["y", "d_y", "v_y"]
    left = names["sv_left_lane"]["sequential"]
    assert len(left) == 12 and all(n.startswith("left") for n in left)
    right = names["sv_right_lane"]["sequential"]
    assert len(right) == 12 and all(n.startswith("right") for n in right)
    assert names["sv_own_lane"]["sequential"] == [
        f"{slot}_{k}" for slot in ("preceding", "following") for k in ("dx", "dy", "dvx", "dvy")]
    assert sorted(names["sv_lateral"]["sequential"]) == sorted(
        n for n in FEATURE_NAMES[4:] if n.endswith(("_dy", "_dvy")))
    assert names["static_class"]["static"] == ["class_m", "class_a", "class_t"]
    assert len(names["static_lanes"]["static"]) == 4
    # The three slot groups together are every SV feature exactly once.
    slots = left + right + names["sv_own_lane"]["sequential"]
    assert sorted(slots) == sorted(FEATURE_NAMES[4:])


def test_without_group_replaces_only_the_group() -> None:
    windows = _windows()
    before = windows.sequences.copy(), windows.static.copy()
    mean = np.arange(N_FEATURES, dtype=np.float64) + 100.0
    share = np.linspace(0.1, 0.7, N_STATIC_FEATURES)
    group = FeatureGroup(sequential=(3, 10), static=(0, 5))
    out = without_group(windows, group, mean, share)
    assert np.all(out.sequences[:, :, 3] == 103.0) and np.all(out.sequences[:, :, 10] == 110.0)
    np.testing.assert_allclose(out.static[:, 0], 0.1)
    np.testing.assert_allclose(out.static[:, 5], share[5], rtol=1e-6)
    others = [f for f in range(N_FEATURES) if f not in (3, 10)]
    np.testing.assert_array_equal(out.sequences[:, :, others], before[0][:, :, others])
    np.testing.assert_array_equal(out.static[:, [1, 2, 3, 4, 6]], before[1][:, [1, 2, 3, 4, 6]])
    # The input is untouched, and labels and identifiers travel along.
    np.testing.assert_array_equal(windows.sequences, before[0])
    np.testing.assert_array_equal(windows.static, before[1])
    np.testing.assert_array_equal(out.labels, windows.labels)


def test_without_static_only_group_keeps_sequences() -> None:
    windows = _windows()
    out = without_group(windows, FEATURE_GROUPS["static_class"], np.zeros(N_FEATURES),
                        np.full(N_STATIC_FEATURES, 0.25))
    np.testing.assert_array_equal(out.sequences, windows.sequences)
    assert np.all(out.static[:, :3] == 0.25)


def test_balanced_figures_by_hand() -> None:
    y_true = np.array([LCL, LCL, LK, LK, LK, LK, LCR, LCR])
    y_pred = np.array([LCL, LK, LK, LCR, LK, LK, LCR, LCL])
    # Balanced subset: rows 0, 1 (LCL), 2, 3 (LK), 6, 7 (LCR): 3 of 6 correct (all 8 rows:
    # 5 of 8, so a figure over every window would differ).
    figures = balanced_figures(y_true, y_pred, np.array([0, 1, 2, 3, 6, 7]))
    assert figures["balanced_accuracy"] == pytest.approx(3 / 6)
    assert figures["recall_LCL"] == pytest.approx(0.5)
    assert figures["recall_LK"] == pytest.approx(0.5)
    assert figures["recall_LCR"] == pytest.approx(0.5)
    # LK false alarms over all four LK windows (rows 2-5), also outside the subset: row 3.
    assert figures["lk_false_alarm_rate"] == pytest.approx(0.25)


def test_balanced_figures_skip_absent_class() -> None:
    y_true = np.array([LK, LK, LCL])
    figures = balanced_figures(y_true, np.array([LK, LK, LK]), np.array([0, 2]))
    assert "recall_LCR" not in figures
    assert figures["recall_LCL"] == 0.0 and figures["balanced_accuracy"] == 0.5
    assert figures["lk_false_alarm_rate"] == 0.0
