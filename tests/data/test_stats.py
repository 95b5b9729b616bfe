"""trajectory_figures: hand-computed counts, lateral wander and congestion figures."""

from __future__ import annotations

import numpy as np
import pytest

from laneintent.data.sites import sim_geometry
from laneintent.data.stats import trajectory_figures
from tests.conftest import make_trajectories

N = 30


def two_vehicles() -> dict[str, np.ndarray]:
    """Vehicle 1 keeps lane 2 at 20 m/s wandering +-0.3 m; vehicle 2 crawls at 2 m/s and moves
    from lane 2 to lane 3 (a right change in NGSIM numbering) half way."""
    frames = np.arange(1, N + 1)
    wander = np.where(frames % 2 == 0, 5.3, 4.7)
    return {
        "vehicle_id": np.repeat([1, 2], N),
        "frame": np.concatenate([frames, frames]),
        "local_x": np.concatenate([wander, np.where(frames <= N // 2, 5.0, 8.5)]),
        "lane_id": np.concatenate([np.full(N, 2), np.where(frames <= N // 2, 2, 3)]),
        "speed": np.concatenate([np.full(N, 20.0), np.full(N, 2.0)]),
    }


def test_counts_wander_and_speeds_match_hand_computation() -> None:
    figures = trajectory_figures(make_trajectories(two_vehicles()), sim_geometry("us101"))
    assert figures["rows"] == 2 * N
    assert figures["vehicles"] == 2
    assert (figures["lane_changes_left"], figures["lane_changes_right"]) == (0, 1)
    assert figures["lane_changes_per_vehicle"] == pytest.approx(0.5)
    # Only vehicle 1 is a lane keeper: its positions alternate 4.7 / 5.3 -> std 0.3.
    assert figures["lane_keep_lateral_std_m"] == pytest.approx(0.3, abs=1e-9)
    assert figures["speed_mean_m_s"] == pytest.approx(11.0)
    assert figures["speed_p10_m_s"] == pytest.approx(2.0)
    assert figures["slow_share"] == pytest.approx(0.5)
    assert figures["duration_s"] == pytest.approx(3.0)


def test_free_flow_has_no_slow_rows() -> None:
    rows = two_vehicles()
    rows["speed"] = np.full(2 * N, 25.0)
    figures = trajectory_figures(make_trajectories(rows), sim_geometry("us101"))
    assert figures["slow_share"] == 0.0
    assert figures["speed_p10_m_s"] == pytest.approx(25.0)
