"""The z-score scaler: biased std over all steps, chunked statistics, constant features."""

from __future__ import annotations

import numpy as np

from laneintent.models.scaling import ZScoreScaler


def test_scaler_uses_the_biased_std_over_all_steps() -> None:
    x = np.random.default_rng(0).normal(3.0, 2.0, (7, 5, 4)).astype(np.float32)
    scaler = ZScoreScaler.fit(x)
    rows = x.reshape(-1, 4).astype(np.float64)
    np.testing.assert_allclose(scaler.mean, rows.mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(scaler.scale, rows.std(axis=0, ddof=0), rtol=1e-12)
    # The unbiased one differs by sqrt(35/34) ≈ 1.4 %: clearly not what was used.
    assert not np.allclose(scaler.scale, rows.std(axis=0, ddof=1), rtol=1e-3)
    z = scaler.transform(x)
    assert z.dtype == np.float32 and z.shape == x.shape
    np.testing.assert_allclose(z.reshape(-1, 4).mean(axis=0), 0.0, atol=1e-6)
    np.testing.assert_allclose(z.reshape(-1, 4).std(axis=0), 1.0, rtol=1e-5)
    np.testing.assert_allclose(scaler.inverse_transform(z), x, rtol=1e-5, atol=1e-5)


def test_scaler_chunks_give_the_same_statistics() -> None:
    x = np.random.default_rng(1).normal(1e3, 1.0, (70_000, 3)).astype(np.float32)  # > 1 chunk
    scaler = ZScoreScaler.fit(x)
    np.testing.assert_allclose(scaler.mean, x.astype(np.float64).mean(axis=0), rtol=1e-12)
    np.testing.assert_allclose(scaler.scale, x.astype(np.float64).std(axis=0), rtol=1e-9)
    expected = ((x - scaler.mean) / scaler.scale).astype(np.float32)
    np.testing.assert_allclose(scaler.transform(x), expected, rtol=1e-6, atol=1e-6)


def test_constant_feature_scales_to_zero() -> None:
    x = np.random.default_rng(2).normal(size=(10, 3, 2)).astype(np.float32)
    x[..., 1] = np.float32(0.1)  # float32 0.1: its float64 mean is not exactly representable
    scaler = ZScoreScaler.fit(x)
    assert scaler.scale[1] == 1.0
    np.testing.assert_allclose(scaler.transform(x)[..., 1], 0.0, atol=1e-7)


def test_transform_rounds_to_float32_once() -> None:
    """z = (x - μ) / s in float64, rounded once: the bits the trained models were fitted on
    (rounding after the subtraction too, as StandardScaler does, changes many of them)."""
    x = np.random.default_rng(3).normal(50.0, 7.0, (40, 5, 3)).astype(np.float32)
    scaler = ZScoreScaler(mean=np.array([50.1, 49.7, 50.3]), scale=np.array([7.1, 6.9, 7.3]))
    expected = ((x.astype(np.float64) - scaler.mean) / scaler.scale).astype(np.float32)
    np.testing.assert_array_equal(scaler.transform(x), expected)
    twice = ((x - scaler.mean).astype(np.float32) / scaler.scale).astype(np.float32)
    assert np.count_nonzero(twice != expected) > 0.1 * x.size
    np.testing.assert_array_equal(scaler.transform(x[0, 0]), expected[0, 0])
