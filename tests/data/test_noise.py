"""Tracking noise: the autocorrelation, derivative and tails it claims."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import kurtosis, norm

from laneintent.data.noise import (
    amplitude_factor,
    amplitude_power,
    glitch_impulses,
    noise_kernel,
    stepwise_track,
    stepwise_update,
    track_starts,
    tracking_noise,
)

N_TRACKS, LENGTH = 600, 400


def _tracks(std: float, **shape: float) -> np.ndarray:
    rng = np.random.default_rng(11)
    starts = np.arange(N_TRACKS) * LENGTH
    noise = tracking_noise(starts, N_TRACKS * LENGTH, std, rng, **shape)
    return noise.reshape(N_TRACKS, LENGTH)


def _autocorrelation(tracks: np.ndarray, lag: int) -> float:
    return float(np.corrcoef(tracks[:, lag:].ravel(), tracks[:, :-lag].ravel())[0, 1])


@pytest.mark.parametrize("correlation_s", [0.5, 1.5])
def test_smooth_noise_has_a_gaussian_autocorrelation(correlation_s: float) -> None:
    tracks = _tracks(0.2, correlation_s=correlation_s)
    assert tracks.std() == pytest.approx(0.2, rel=0.04)
    for lag_s in (0.2, 0.5, 1.0, 2.0):
        lag = round(lag_s / 0.1)
        expected = np.exp(-lag_s**2 / (2 * correlation_s**2))
        assert _autocorrelation(tracks, lag) == pytest.approx(expected, abs=0.03), lag_s


def test_differentiated_smooth_noise_is_small_and_jitter_is_not() -> None:
    smooth = _tracks(0.2, correlation_s=1.5)
    v_smooth = np.diff(smooth, axis=1) / 0.1
    # std / correlation time: 0.2 m over 1.5 s is ~0.13 m/s of lateral "velocity".
    assert v_smooth.std() == pytest.approx(0.2 / 1.5, rel=0.06)
    jittery = _tracks(0.0, jitter_std=0.05)
    v_jitter = np.diff(jittery, axis=1) / 0.1
    # White: sqrt(2) x 0.05 m / 0.1 s = 0.71 m/s, uncorrelated from frame to frame.
    assert v_jitter.std() == pytest.approx(np.sqrt(2) * 0.5, rel=0.03)
    assert abs(_autocorrelation(jittery, 1)) < 0.02


def test_amplitude_spread_keeps_the_std_and_makes_tails_heavier() -> None:
    plain = _tracks(0.2, correlation_s=1.0)
    spread = _tracks(0.2, correlation_s=1.0, amplitude_spread=0.8)
    assert spread.std() == pytest.approx(0.2, rel=0.1)
    per_track = spread.std(axis=1)
    assert per_track.max() / per_track.min() > 10  # some vehicles are tracked far worse
    assert kurtosis(spread.ravel()) > kurtosis(plain.ravel()) + 1.0


def test_amplitude_bound_caps_the_worst_tracks_only() -> None:
    z = np.random.default_rng(5).standard_normal(400_000)
    free, capped = amplitude_factor(0.8, z), amplitude_factor(0.8, z, 4.0)
    assert free.max() > 10 and capped.max() == 4.0
    # exp(0.8 z - 0.64) reaches 4 at z = (ln 4 + 0.64) / 0.8 = 2.53: 0.57 % of the tracks.
    assert np.mean(capped == 4.0) == pytest.approx(norm.sf((np.log(4) + 0.64) / 0.8), rel=0.05)
    np.testing.assert_array_equal(capped[free < 4], free[free < 4])
    # E[factor**2]: 1 unbounded; Phi(a - 2s) + c**2 (1 - Phi(a)) = 0.915 with the bound.
    assert np.mean(free**2) == pytest.approx(amplitude_power(0.8), rel=0.05)
    assert amplitude_power(0.8) == 1.0
    assert np.mean(capped**2) == pytest.approx(amplitude_power(0.8, 4.0), rel=0.01)
    assert amplitude_power(0.8, 4.0) == pytest.approx(0.915, abs=0.001)
    assert amplitude_power(0.0, 4.0) == 1.0


def test_bounded_tracks_have_at_most_the_bound_times_the_std() -> None:
    bounded = _tracks(0.2, correlation_s=1.0, amplitude_spread=0.8, amplitude_max=3.0)
    per_track = bounded.std(axis=1)
    # A track of 40 s is ~40 correlation times long: its std is within ~15 % of its scale.
    assert per_track.max() < 0.2 * 3.0 * 1.2
    assert bounded.std() == pytest.approx(0.2 * np.sqrt(amplitude_power(0.8, 3.0)), rel=0.1)


def test_tracks_are_independent_and_zero_noise_is_zero() -> None:
    tracks = _tracks(0.2, correlation_s=1.5)
    # A track does not continue where the previous one ended.
    across = np.corrcoef(tracks[1:, 0], tracks[:-1, -1])[0, 1]
    assert abs(across) < 0.12
    rng = np.random.default_rng(0)
    assert not tracking_noise(np.array([0, 5]), 9, 0.0, rng).any()
    lengths = np.array([3, 7, 1])
    starts = np.r_[0, np.cumsum(lengths)[:-1]]
    assert tracking_noise(starts, int(lengths.sum()), 0.1, rng).shape == (11,)


def test_glitch_impulses_are_sparse_with_unit_variance() -> None:
    impulses = glitch_impulses((2000, 500), 0.4, np.random.default_rng(3))
    # 0.4 glitches per second at 10 Hz: 4 % of the frames carry one, each N(0, 1) / sqrt(0.04).
    assert np.mean(impulses != 0) == pytest.approx(0.04, rel=0.02)
    assert impulses.var() == pytest.approx(1.0, rel=0.03)
    assert np.abs(impulses[impulses != 0]).mean() == pytest.approx(np.sqrt(2 / np.pi) / 0.2,
                                                                   rel=0.02)
    for rate in (0.0, 10.5):
        with pytest.raises(ValueError, match="glitch_rate_hz"):
            glitch_impulses((3,), rate, np.random.default_rng(0))


@pytest.mark.parametrize("rate_hz", [0.4, 2.0])
def test_glitches_have_the_std_autocorrelation_and_tails_they_claim(rate_hz: float) -> None:
    glitches = _tracks(0.0, glitch_std=0.05, glitch_correlation_s=0.2, glitch_rate_hz=rate_hz)
    assert glitches.std() == pytest.approx(0.05, rel=0.05)
    for lag_s in (0.1, 0.2, 0.4):
        lag = round(lag_s / 0.1)
        expected = np.exp(-lag_s**2 / (2 * 0.2**2))
        assert _autocorrelation(glitches, lag) == pytest.approx(expected, abs=0.03), lag_s
    # Sparse impulses of kurtosis 3 / p through a unit-energy kernel k: excess kurtosis
    # (3 / p - 3) * sum(k**4); 4 % of frames: ~7.7, 20 %: ~1.3 (a Gaussian process: 0).
    share = rate_hz * 0.1
    expected_excess = (3 / share - 3) * np.sum(noise_kernel(0.2) ** 4)
    assert kurtosis(glitches.ravel()) == pytest.approx(expected_excess, rel=0.15)


def test_glitches_add_to_the_smooth_noise_without_changing_its_draws() -> None:
    smooth = _tracks(0.2, correlation_s=1.5)
    both = _tracks(0.2, correlation_s=1.5, glitch_std=0.05)
    # Glitches are drawn after the smooth part: the difference is the glitches alone.
    added = both - smooth
    assert added.std() == pytest.approx(0.05, rel=0.05)
    assert abs(np.corrcoef(added.ravel(), smooth.ravel())[0, 1]) < 0.01
    v_added = np.diff(added, axis=1) / 0.1
    v_smooth = np.diff(smooth, axis=1) / 0.1
    # The glitches' velocity is of a 0.2 s process: ~0.05 / 0.2 m/s, twice the smooth part's.
    assert v_added.std() > 1.5 * v_smooth.std()
    assert kurtosis(v_added.ravel()) > 5


def test_glitch_impulses_vary_in_rate_not_in_size() -> None:
    rate = np.where(np.arange(1000) < 500, 0.4, 2.0)[None, :].repeat(2000, axis=0)
    impulses = glitch_impulses(rate.shape, rate, np.random.default_rng(3), base_rate_hz=0.4)
    slow, fast = impulses[:, :500], impulses[:, 500:]
    assert np.mean(slow != 0) == pytest.approx(0.04, rel=0.03)
    assert np.mean(fast != 0) == pytest.approx(0.2, rel=0.02)
    # Each impulse as large as at the base rate: N(0, 1) / sqrt(0.04) on both halves.
    for part in (slow, fast):
        assert np.abs(part[part != 0]).mean() == pytest.approx(np.sqrt(2 / np.pi) / 0.2,
                                                               rel=0.03)
    # One rate for all: the draws of the scalar rate, impulse for impulse.
    same = glitch_impulses((50, 40), np.full((50, 40), 0.4), np.random.default_rng(5),
                           base_rate_hz=0.4)
    np.testing.assert_array_equal(same, glitch_impulses((50, 40), 0.4,
                                                        np.random.default_rng(5)))
    # At most one impulse per frame: a rate above 10 per second fills every frame.
    full = glitch_impulses((4, 6), np.full((4, 6), 40.0), np.random.default_rng(0),
                           base_rate_hz=0.4)
    assert np.all(full != 0)
    with pytest.raises(ValueError, match="one value"):
        glitch_impulses((3,), np.full(3, 0.4), np.random.default_rng(0))
    with pytest.raises(ValueError, match="negative"):
        glitch_impulses((3,), np.array([0.4, -1.0, 0.4]), np.random.default_rng(0),
                        base_rate_hz=0.4)


def test_glitches_follow_the_lateral_speed_where_their_bump_begins() -> None:
    # Half the tracks still, half moving sideways at 1 m/s in rows 100-119 only. Base rate 0.1
    # per second, +2 per second per m/s: 2.1 per second on the moving rows, 21 times the
    # variance of the base rate's glitches (each glitch as large).
    length, n_tracks = 300, 400
    starts = np.arange(2 * n_tracks) * length
    speed = np.zeros((2 * n_tracks, length))
    speed[n_tracks:, 100:120] = 1.0
    glitches = tracking_noise(starts, 2 * n_tracks * length, 0.0, np.random.default_rng(2),
                              glitch_std=0.05, glitch_correlation_s=0.2, glitch_rate_hz=0.1,
                              glitch_rate_per_m_s=2.0,
                              lateral_speed=speed.ravel()).reshape(2 * n_tracks, length)
    still, moving = glitches[:n_tracks], glitches[n_tracks:]
    half = len(noise_kernel(0.2)) // 2
    # A bump that begins at row r covers rows r .. r + 2h: the moving rows' glitches fill
    # rows 100 .. 119 + 2h, centred h rows after the rows that drew them.
    inside = moving[:, 100 + half:120 + half]
    assert inside.var() == pytest.approx(0.05**2 * 21, rel=0.15)
    assert moving[:, :100].var() == pytest.approx(0.05**2, rel=0.25)
    assert moving[:, 120 + 2 * half + 1:].var() == pytest.approx(0.05**2, rel=0.2)
    assert still.var() == pytest.approx(0.05**2, rel=0.2)
    with pytest.raises(ValueError, match="lateral speed"):
        tracking_noise(starts, 2 * n_tracks * length, 0.0, np.random.default_rng(2),
                       glitch_std=0.05, glitch_rate_per_m_s=1.0)


def test_stepwise_track_holds_then_catches_up_at_its_speed() -> None:
    # Track 1 moves right 0.06 m a frame; the tracker holds until the vehicle is 0.15 m away
    # (frame 3: 0.18), moves 0.15 m a frame (1.5 m/s) toward it, lands on it once within a
    # step (frame 4: 0.24) and holds again until frame 7 (0.42, 0.18 away). Track 2 stays
    # within 0.15 m of where it began and is never moved; track 3 steps back to the left.
    first = np.arange(9) * 0.06
    second = np.array([1.0, 1.1, 0.9, 1.14])
    third = np.array([5.0, 4.8, 4.8, 4.8])
    out = stepwise_track(np.concatenate([first, second, third]), np.array([0, 9, 13]),
                         0.15, 1.5)
    np.testing.assert_allclose(out[:9], [0, 0, 0, 0.15, 0.24, 0.24, 0.24, 0.39, 0.48])
    np.testing.assert_allclose(out[9:13], [1.0] * 4)
    np.testing.assert_allclose(out[13:], [5.0, 4.85, 4.8, 4.8])
    assert stepwise_track(np.zeros(0), np.zeros(0, dtype=np.int64), 0.15, 1.0).shape == (0,)


def test_stepwise_update_is_one_frame_of_the_track() -> None:
    rng = np.random.default_rng(3)
    positions = np.cumsum(rng.normal(0.0, 0.04, (50, 30)), axis=1)
    whole = stepwise_track(positions.ravel(), np.arange(50) * 30, 0.1, 0.8).reshape(50, 30)
    held, moving = positions[:, 0].copy(), np.zeros(50, dtype=bool)
    for column in range(30):
        held, moving = stepwise_update(held, moving, positions[:, column], 0.1, 0.8)
        np.testing.assert_array_equal(held, whole[:, column])
    # Never further from the vehicle than a step plus a frame of catching up behind it.
    assert np.abs(whole - positions).max() < 0.1 + 0.08 + 4 * 0.04


def test_track_starts_marks_the_first_row_of_each_run() -> None:
    assert track_starts(np.array([4, 4, 9, 9, 9, 2])).tolist() == [0, 2, 5]
    assert track_starts(np.array([], dtype=int)).tolist() == []
