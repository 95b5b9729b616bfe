"""Video-tracking error: the position noise of the simulated default and of robustness checks.

NGSIM positions come from tracking vehicles in video. Their error is mostly *slow*: a box that
drifts over a vehicle's outline for a second or two. Such an error barely moves a lateral
velocity differentiated from the track; frame-to-frame jitter does (0.1 m of white jitter alone
gives ~1.4 m/s at 10 Hz). Real NGSIM tracks also *glitch*: now and then the box jumps by a
decimetre or two for a fraction of a second and comes back, which a lateral velocity
differentiated from the track shows as a short spike (the real sample's |v_y| decorrelates
within 0.3 s and has a heavy tail where a smooth error alone keeps it correlated for a second).
:func:`tracking_noise` draws all three, per track. :func:`stepwise_track` is a fourth kind,
off by default: a tracker whose lateral estimate moves in steps (measured against the real
sample, README "Stepwise lateral tracker").
"""

from __future__ import annotations

import numpy as np
from scipy.signal import fftconvolve
from scipy.special import ndtr

from laneintent.data.schema import FRAME_PERIOD_S

NOISE_KERNEL_SPAN = 4.0
"""The smoothing kernel of the tracking noise reaches this many of its standard deviations."""


def tracking_noise(track_start: np.ndarray, n_rows: int, std: float,
                   rng: np.random.Generator, *, correlation_s: float = 1.0,
                   jitter_std: float = 0.0, amplitude_spread: float = 0.0,
                   amplitude_max: float = np.inf, glitch_std: float = 0.0,
                   glitch_correlation_s: float = 0.2, glitch_rate_hz: float = 0.4,
                   glitch_rate_per_m_s: float = 0.0, lateral_speed: np.ndarray | None = None
                   ) -> np.ndarray:
    """Per-row tracking noise, shape ``(n_rows,)``, independent per track.

    ``track_start`` holds the first row of each track (rows sorted by track, then frame).
    The smooth part is white noise convolved with a Gaussian kernel of standard deviation
    ``correlation_s / sqrt(2)`` (normalised to unit variance, then scaled to ``std``): a
    stationary process with autocorrelation ``exp(-lag**2 / (2 correlation_s**2))``, whose
    backward difference over one frame has standard deviation ``~std / correlation_s`` m/s.
    ``jitter_std``: independent white noise per frame on top (raw video tracking).
    ``amplitude_spread``: some vehicles are tracked worse than others (size, occlusion), so
    each track's smooth part is scaled by ``exp(s z - s**2)``, ``z ~ N(0, 1)``, ``s`` =
    ``amplitude_spread``; ``E[factor**2] = 1`` keeps the overall standard deviation at ``std``
    while the tails grow heavier. ``amplitude_max`` bounds the factor: an unbounded log-normal
    gives a rare track metres of error (a lane's width, beyond any video tracker, and off the
    road: :func:`laneintent.data.sources.sim_fcd.check_noisy_lateral`), and the bound lowers
    ``E[factor**2]`` to :func:`amplitude_power`.
    ``glitch_std``: glitches on top, of overall standard deviation ``glitch_std``
    (:func:`glitch_impulses` convolved with the Gaussian kernel of ``glitch_correlation_s``): the
    autocorrelation of a smooth part of that correlation time, but a sparse, heavy-tailed one,
    ``glitch_rate_hz`` glitches per second on average.
    ``glitch_rate_per_m_s``: glitches come more often while the vehicle moves sideways, at
    ``glitch_rate_hz + glitch_rate_per_m_s * lateral_speed`` per second (``lateral_speed``:
    the true |lateral speed| per row, m/s, ``(n_rows,)``), each glitch as large as at the base
    rate (:func:`glitch_impulses`); a glitch's rate is that of the row where its bump begins
    (its first row under the kernel), so a causal generator can draw it the same way.
    """
    if n_rows == 0 or (std <= 0 and jitter_std <= 0 and glitch_std <= 0):
        return np.zeros(n_rows)
    lengths = np.diff(np.append(track_start, n_rows))
    width = int(lengths.max())
    padded = np.zeros((len(lengths), width))
    if std > 0:
        kernel = noise_kernel(correlation_s)
        half = len(kernel) // 2
        white = rng.standard_normal((len(lengths), width + 2 * half))
        factor = amplitude_factor(amplitude_spread, rng.standard_normal((len(lengths), 1)),
                                  amplitude_max)
        padded += std * factor * fftconvolve(white, kernel[None, :], mode="valid", axes=1)
    if jitter_std > 0:
        padded += jitter_std * rng.standard_normal((len(lengths), width))
    if glitch_std > 0:
        kernel = noise_kernel(glitch_correlation_s)
        half = len(kernel) // 2
        rate = glitch_rates(glitch_rate_hz, glitch_rate_per_m_s, lateral_speed, n_rows)
        if np.ndim(rate):
            # Impulse k's bump begins at row k - 2h: it draws at that row's rate.
            rate = _by_track(rate, track_start, lengths, width + 2 * half, 2 * half)
        impulses = glitch_impulses((len(lengths), width + 2 * half), rate, rng,
                                   base_rate_hz=glitch_rate_hz)
        padded += glitch_std * fftconvolve(impulses, kernel[None, :], mode="valid", axes=1)
    mask = np.arange(width)[None, :] < lengths[:, None]
    return padded[mask]


def glitch_impulses(shape: tuple[int, ...], rate_hz: float | np.ndarray,
                    rng: np.random.Generator, base_rate_hz: float | None = None) -> np.ndarray:
    """Sparse driving noise of the glitches: a frame carries an impulse with probability
    ``p = rate_hz * FRAME_PERIOD_S`` (a normal draw over ``sqrt(p0)``), else 0.

    ``p0`` is the share of ``base_rate_hz`` (default ``rate_hz``), so at the base rate the
    impulses have unit variance; ``rate_hz`` may vary per frame (an array of ``shape``), more
    impulses of the same size where it is higher, at most one per frame. The normal draws come
    first, then the uniform ones, each of ``shape``.
    """
    base = rate_hz if base_rate_hz is None else base_rate_hz
    if np.ndim(base) != 0 or not 0 < base * FRAME_PERIOD_S <= 1:
        raise ValueError(f"glitch_rate_hz = {base}: must be one value in "
                         f"(0, {1 / FRAME_PERIOD_S:g}]")
    share = np.minimum(np.asarray(rate_hz, dtype=np.float64) * FRAME_PERIOD_S, 1.0)
    if np.any(share < 0):
        raise ValueError("glitch rates must not be negative")
    size = rng.standard_normal(shape)
    return np.where(rng.random(shape) < share, size / np.sqrt(base * FRAME_PERIOD_S), 0.0)


def glitch_rates(rate_hz: float, rate_per_m_s: float, lateral_speed: np.ndarray | None,
                 n: int) -> float | np.ndarray:
    """Glitches per second: ``rate_hz``, or with ``rate_per_m_s > 0`` per row ``rate_hz +
    rate_per_m_s * |lateral_speed|`` (``(n,)``, m/s; required then)."""
    if rate_per_m_s <= 0:
        return rate_hz
    if lateral_speed is None or len(lateral_speed) != n:
        raise ValueError("glitch_rate_per_m_s > 0 needs the lateral speed of every row")
    return rate_hz + rate_per_m_s * np.abs(np.asarray(lateral_speed, dtype=np.float64))


def _by_track(values: np.ndarray, track_start: np.ndarray, lengths: np.ndarray, width: int,
              lead: int = 0) -> np.ndarray:
    """``(K, width)``: per track, at column ``k`` the value of its row ``k - lead`` of
    ``values (n_rows,)``, clipped to the track's rows (a track's first / last row repeated).
    """
    offset = np.clip(np.arange(width)[None, :] - lead, 0, (lengths - 1)[:, None])
    return values[track_start[:, None] + offset]


def noise_kernel(correlation_s: float) -> np.ndarray:
    """The smoothing kernel of :func:`tracking_noise`, shape ``(2 h + 1,)``, unit energy.

    A Gaussian of standard deviation ``correlation_s / sqrt(2)`` over
    ``±NOISE_KERNEL_SPAN`` of its standard deviations: white noise convolved with it has unit
    variance and autocorrelation ``exp(-lag**2 / (2 correlation_s**2))``.
    """
    sigma_frames = correlation_s / np.sqrt(2.0) / FRAME_PERIOD_S
    half = max(1, int(np.ceil(NOISE_KERNEL_SPAN * sigma_frames)))
    offsets = np.arange(-half, half + 1)
    kernel = np.exp(-0.5 * (offsets / sigma_frames) ** 2)
    kernel /= np.sqrt(np.sum(kernel**2))
    return kernel


def amplitude_factor(amplitude_spread: float, z: np.ndarray,
                     amplitude_max: float = np.inf) -> np.ndarray:
    """Per-track scale ``min(exp(s z - s**2), amplitude_max)`` of the smooth noise, from
    standard normal draws ``z``; see :func:`tracking_noise`."""
    return np.minimum(np.exp(amplitude_spread * z - amplitude_spread**2), amplitude_max)


def amplitude_power(amplitude_spread: float, amplitude_max: float = np.inf) -> float:
    """``E[factor**2]`` of :func:`amplitude_factor`: the noise variance as a share of ``std**2``.

    With ``a = (ln c + s**2) / s`` the draw ``z`` at which the factor reaches the bound ``c``:
    ``Phi(a - 2 s) + c**2 (1 - Phi(a))`` (1 without a bound, or without a spread and ``c >= 1``).
    """
    s, c = amplitude_spread, amplitude_max
    if s == 0:
        return min(1.0, c) ** 2
    if not np.isfinite(c):
        return 1.0
    a = (np.log(c) + s**2) / s
    return float(ndtr(a - 2 * s) + c**2 * (1 - ndtr(a)))


def track_starts(track: np.ndarray) -> np.ndarray:
    """First row of each run of equal ``track`` values (rows sorted by track), shape ``(K,)``."""
    track = np.asarray(track)
    if len(track) == 0:
        return np.zeros(0, dtype=np.int64)
    return np.flatnonzero(np.r_[True, track[1:] != track[:-1]])


def stepwise_track(position: np.ndarray, track_start: np.ndarray, step_m: float,
                   speed_m_s: float) -> np.ndarray:
    """A tracker's lateral estimate that moves in steps, shape ``(n_rows,)`` (m).

    ``position``: the true positions ``(n_rows,)``, rows sorted by track then frame, tracks
    starting at ``track_start``. Per track the estimate starts at the first position and holds
    until the vehicle is ``step_m`` or more from it; it then moves toward the vehicle at
    ``speed_m_s`` until it reaches it, and holds again (:func:`stepwise_update`, one frame at a
    time, as the live loop applies it). A lane change thus shows as bursts of lateral velocity
    toward the new lane, the real track's pattern before a crossing
    (``fidelity.json`` ``vehicle_lateral.jump_share``), where a symmetric error jumps either way.
    """
    n = len(position)
    if n == 0:
        return np.zeros(0)
    lengths = np.diff(np.append(track_start, n))
    width = int(lengths.max())
    padded = _by_track(np.asarray(position, dtype=np.float64), track_start, lengths, width)
    out = np.empty_like(padded)
    held = padded[:, 0].copy()
    moving = np.zeros(len(lengths), dtype=bool)
    for column in range(width):
        held, moving = stepwise_update(held, moving, padded[:, column], step_m, speed_m_s)
        out[:, column] = held
    return out[np.arange(width)[None, :] < lengths[:, None]]


def stepwise_update(held: np.ndarray, moving: np.ndarray, position: np.ndarray, step_m: float,
                    speed_m_s: float) -> tuple[np.ndarray, np.ndarray]:
    """One frame of :func:`stepwise_track` for ``(n,)`` tracks: the new estimates and whether
    each is still catching up, from the previous ones and this frame's true positions."""
    gap = position - held
    frame_step = speed_m_s * FRAME_PERIOD_S
    moving = moving | (np.abs(gap) >= step_m)
    arrives = moving & (np.abs(gap) <= frame_step)
    held = np.where(arrives, position, np.where(moving, held + frame_step * np.sign(gap), held))
    return held, moving & ~arrives
