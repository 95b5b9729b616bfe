"""Config of the ``live`` stage: the predictor inside a running SUMO scene."""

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

    def __post_init__(self) -> None:
        if not self.lead_thresholds_s:
            raise ConfigError("params: live.lead_thresholds_s = []: give at least one lead time")

    @property
    def recording_index(self) -> int:
        """Index of :attr:`recording` in the site's recordings (``download.sim`` lists)."""
        return LIVE_RECORDINGS.index(self.recording)
