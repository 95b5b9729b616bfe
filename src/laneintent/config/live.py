"""Config of the stream decision: the ``operating`` stage (where to decide) and the ``live``
stage (the predictor inside a running SUMO scene)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from laneintent.config.validation import limits
from laneintent.errors import ConfigError

LIVE_RECORDINGS = ("mild", "moderate", "heavy")
"""Names of the simulated recordings of a site, in the order of ``download.sim`` lists."""


@dataclass(frozen=True)
class LiveConfig:
    """``live`` stage (:mod:`laneintent.live`).

    The scene is recording ``recording`` of ``site`` exactly as ``download.source = sim``
    simulates it (network, demand, bottleneck, seeds, tracking noise and lane ids of
    ``download.sim``), stepped through libsumo for ``duration_s`` simulated seconds after the
    ``download.sim.warmup_s`` warm-up. Every 0.1 s each vehicle with a full history is scored;
    a side is *announced* once its probability is at least ``threshold`` on
    ``consecutive_steps`` consecutive steps. An announcement is matched to a lane-border
    crossing of its side at most ``horizon_s`` later (keep equal to ``preprocess.horizon_s``);
    the lead-time shares are reported at ``lead_thresholds_s``, the lead-time histogram in bins
    of ``histogram_bin_s``, intervals by a vehicle bootstrap (``bootstrap_resamples``,
    ``bootstrap_level``). ``threads``: torch/BLAS threads of the loop (latency is measured on
    one core by default; a result key, as the latency figures are results of this stage).
    """

    site: Literal["us101", "i80"] = "us101"
    recording: Literal["mild", "moderate", "heavy"] = "heavy"
    duration_s: float = field(default=120.0, metadata=limits(gt=0, max=3600))
    threshold: float = field(default=0.5, metadata=limits(gt=0, lt=1))
    consecutive_steps: int = field(default=3, metadata=limits(min=1, max=100))
    horizon_s: float = field(default=4.0, metadata=limits(gt=0, max=20))
    lead_thresholds_s: tuple[float, ...] = field(default=(1.0, 2.0),
                                                 metadata=limits(gt=0, max=20))
    histogram_bin_s: float = field(default=0.25, metadata=limits(gt=0, max=5))
    bootstrap_resamples: int = field(default=1000, metadata=limits(min=10, max=100000))
    bootstrap_level: float = field(default=0.95, metadata=limits(gt=0, lt=1))
    threads: int = field(default=1, metadata=limits(min=1, max=64))
    decision: Literal["chosen", "fixed"] = "chosen"

    def __post_init__(self) -> None:
        if not self.lead_thresholds_s:
            raise ConfigError("params: live.lead_thresholds_s = []: give at least one lead time")

    @property
    def recording_index(self) -> int:
        """Index of :attr:`recording` in the site's recordings (``download.sim`` lists)."""
        return LIVE_RECORDINGS.index(self.recording)


@dataclass(frozen=True)
class OperatingConfig:
    """``operating`` stage: the default operating point of the stream decision.

    Every window of a seeded ``vehicle_share`` of the simulated test vehicles is scored (a
    stream, lane keeping included) and the vehicles are split in two halves. On the *tuning*
    half the announcer (``live``'s rule) is replayed for every threshold of ``thresholds`` and
    every number of ``consecutive_steps``; the chosen point has the highest share of lane
    changes announced at least ``lead_s`` ahead with at most
    ``max_false_alarms_per_vehicle_hour`` (the fewest false alarms when no point reaches
    that). The *report* half measures it, beside ``live.threshold`` /
    ``live.consecutive_steps``, with vehicle-bootstrap intervals (``bootstrap_resamples``,
    ``bootstrap_level``); calibration under the priors uses ``calibration_bins``
    equal-width confidence bins.
    """

    vehicle_share: float = field(default=0.2, metadata=limits(gt=0, max=1))
    thresholds: tuple[float, ...] = field(
        default=(0.5, 0.7, 0.8, 0.85, 0.88, 0.9, 0.91, 0.92, 0.925, 0.93, 0.935, 0.94, 0.945),
        metadata=limits(gt=0, lt=1))
    consecutive_steps: tuple[int, ...] = field(default=(1, 3, 5, 10, 20),
                                               metadata=limits(min=1, max=100))
    lead_s: float = field(default=1.0, metadata=limits(gt=0, max=20))
    max_false_alarms_per_vehicle_hour: float = field(default=10.0, metadata=limits(min=0))
    bootstrap_resamples: int = field(default=1000, metadata=limits(min=10, max=100000))
    bootstrap_level: float = field(default=0.95, metadata=limits(gt=0, lt=1))
    calibration_bins: int = field(default=10, metadata=limits(min=2, max=1000))

    def __post_init__(self) -> None:
        for name in ("thresholds", "consecutive_steps"):
            values = getattr(self, name)
            if not values:
                raise ConfigError(f"params: operating.{name} = []: give at least one value")
            if len(set(values)) != len(values):
                raise ConfigError(f"params: operating.{name} = {list(values)}: a value "
                                  "is listed twice")
