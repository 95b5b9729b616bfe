"""Trajectory sources: SUMO simulation (``sim``), the US DOT portal (``ngsim``), local files.

Every source yields :class:`Recording` objects holding a canonical trajectory table
(:data:`laneintent.data.schema.TRAJECTORY_SCHEMA`) that went through the one NGSIM normaliser
(:func:`laneintent.data.sources.ngsim_format.normalise`), so real and simulated data share a path.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import pyarrow as pa


@dataclass(frozen=True)
class Recording:
    """One 15-minute period (or its simulated counterpart) of one site.

    ``repairs`` counts what the normaliser fixed (e.g. ``duplicate_rows_dropped``);
    ``figures`` carries source-specific numbers for ``metrics/download.json`` (e.g. the
    simulation's wall time).
    """

    site: str
    recording: str
    table: pa.Table
    repairs: Mapping[str, int] = field(default_factory=dict)
    figures: Mapping[str, float] = field(default_factory=dict)
