"""Config of the scoring stages: ``evaluate``, ``generalize`` and ``transfer``."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from laneintent.config.data import SmoothingConfig
from laneintent.config.validation import limits, performance_limits
from laneintent.errors import ConfigError

# ---------------------------------------------------------------------------------------------
# evaluate / generalize


@dataclass(frozen=True)
class EvaluateConfig:
    """``evaluate`` stage: how the paper's measures are computed (§III-E).

    A lane change predicted as LK counts as a (critical) FN only when its TTLC ≤
    ``critical_ttlc_s``; detection curves use TTLC bins of ``ttlc_bin_s`` up to ``horizon_s``
    (keep equal to ``preprocess.horizon_s``); calibration uses ``calibration_bins``
    equal-width confidence bins; intervals are percentile bootstraps over test vehicles.
    ``event_thresholds_s``: TTLCs at which the lane-change event measures report the share of
    events flagged with the correct side (:mod:`laneintent.evaluation.events`; also used by
    ``transfer``).
    """

    critical_ttlc_s: float = field(default=1.5, metadata=limits(gt=0))
    ttlc_bin_s: float = field(default=0.1, metadata=limits(gt=0))
    horizon_s: float = field(default=4.0, metadata=limits(gt=0))
    calibration_bins: int = field(default=10, metadata=limits(min=2, max=1000))
    bootstrap_resamples: int = field(default=1000, metadata=limits(min=10, max=100000))
    bootstrap_level: float = field(default=0.95, metadata=limits(gt=0, lt=1))
    event_thresholds_s: tuple[float, ...] = field(default=(1.0, 2.0, 3.0),
                                                  metadata=limits(gt=0, max=10))


@dataclass(frozen=True)
class GeneralizeConfig:
    """``generalize`` stage: train on one site, test on the other (paper §IV-B).

    Per direction one autoencoder (``train_ae`` settings) is trained on the source site's
    training windows; on it an ensemble of ``n_estimators`` members (paper: 5) is fitted with
    and without the static features (AE-SVM5★ / AE-SVM5); its first member alone is the
    single-learner AE-SVM★ / AE-SVM. The target site's windows (``target_split``: all its
    windows, or only its test vehicles) are balanced like the evaluate stage's test set.
    ``pair``: the two sites, trained on one and scored on the other both ways (both must be in
    ``base.sites``; e.g. ``[us101, highd]`` for NGSIM ↔ highD).
    ``threads``: torch and BLAS threads of each direction (0 = the libraries' defaults);
    ``workers``: 2 runs the two directions side by side in two processes (each holding its
    own windows), 1 one after the other; the results are the same.
    """

    n_estimators: int = field(default=5, metadata=limits(min=1, max=1000))
    target_split: Literal["all", "test"] = "all"
    pair: tuple[Literal["us101", "i80", "highd"], ...] = ("us101", "i80")
    threads: int = field(default=1, metadata=limits(min=0, max=1024))
    workers: int = field(default=2, metadata=performance_limits(min=1, max=2))

    def __post_init__(self) -> None:
        if len(self.pair) != 2 or self.pair[0] == self.pair[1]:
            raise ConfigError(f"params: generalize.pair = {list(self.pair)}: name two "
                              "different sites")

    @property
    def directions(self) -> tuple[tuple[str, str], tuple[str, str]]:
        """(source, target) both ways, the first site of ``pair`` first."""
        first, second = self.pair
        return (first, second), (second, first)


# ---------------------------------------------------------------------------------------------
# transfer


@dataclass(frozen=True)
class AddedNoiseConfig:
    """Tracking noise added to the real sample's positions for a robustness check
    (:func:`laneintent.data.noise.tracking_noise`): ``lateral_m`` / ``longitudinal_m`` = std of the
    smooth part with correlation time ``correlation_s``, ``jitter_m`` = std of white
    frame-to-frame jitter (both axes). The defaults are fitted to raw NGSIM US-101 rows
    (``studies/raw_noise_fit.py``): the shipped sample's lane keepers are already as rough as raw
    rows laterally, so the fitted lateral noise is next to none."""

    lateral_m: float = field(default=0.01, metadata=limits(min=0, max=2))
    longitudinal_m: float = field(default=0.3, metadata=limits(min=0, max=5))
    correlation_s: float = field(default=1.0, metadata=limits(gt=0, max=30))
    jitter_m: float = field(default=0.0, metadata=limits(min=0, max=2))


HEAVY_NOISE = AddedNoiseConfig(lateral_m=0.15, longitudinal_m=0.3, correlation_s=1.0,
                               jitter_m=0.05)
"""The stress test's noise (``transfer.heavy_noise``): several times raw NGSIM's."""


@dataclass(frozen=True)
class TransferConfig:
    """``transfer`` stage: the trained ensemble on the real reference sample.

    ``sample``: an NGSIM text file (plain or ``.gz``) of US-101 rows to score instead of the
    shipped sample (empty = :func:`laneintent.data.reference.reference_sample_path`).
    ``added_noise``: the noise of raw NGSIM rows (fitted to the shipped raw rows), scored beside
    the clean sample (``noisy``); ``heavy_noise``: a stress test well beyond it (``heavy``).
    ``input_smoothing``: the smoothing of both noisy variants' second scoring
    (``noisy_smoothed``, ``heavy_smoothed``): the same model, only its real input smoothed, as
    :class:`~laneintent.predictor.Predictor` does with ``input_smoothing``.
    """

    sample: str = ""
    added_noise: AddedNoiseConfig = field(default_factory=AddedNoiseConfig)
    heavy_noise: AddedNoiseConfig = field(default_factory=lambda: HEAVY_NOISE)
    input_smoothing: SmoothingConfig = field(
        default_factory=lambda: SmoothingConfig(method="savgol"))
