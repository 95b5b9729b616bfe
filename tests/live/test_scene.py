"""The live scene is the download's simulated recording: same vehicles, frames, lanes."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from laneintent.config import DownloadConfig
from laneintent.data.schema import FEET
from laneintent.data.sites import sim_geometry
from laneintent.data.sources.sim import scene_command, simulate_ngsim_rows
from laneintent.live.loop import recorded_table, scene_steps
from laneintent.live.scene import SumoScene
from laneintent.live.tracking import LiveTracks

pytestmark = pytest.mark.slow


def test_live_rows_are_the_download_rows_up_to_the_noise_draws(tmp_path: Path) -> None:
    sim = dataclasses.replace(DownloadConfig().sim, warmup_s=20.0, duration_s=10.0)
    offline = None
    for recording, rows, _ in simulate_ngsim_rows("us101", sim, seed=3, workdir=tmp_path / "a"):
        if recording == "0820am-0835am":
            offline = rows.sort_values(["Vehicle_ID", "Frame_ID"])
    assert offline is not None
    command, noise_seed = scene_command("us101", sim, seed=3, index=2, workdir=tmp_path / "b")
    with SumoScene(command) as scene:
        steps = [rows for rows, _ in scene_steps(
            scene, LiveTracks(sim_geometry("us101"), sim, noise_seed), sim.warmup_s,
            sim.duration_s)]
    live = recorded_table(steps, "us101", "0820am-0835am", 0)
    # The download keeps one more frame (FCD up to and including the end time).
    offline = offline[offline["Frame_ID"] <= len(steps)]
    assert len(offline) == live.num_rows > 1000
    for ngsim, canonical in (("Vehicle_ID", "vehicle_id"), ("Frame_ID", "frame"),
                             ("Lane_ID", "lane_id"), ("v_Class", "v_class")):
        np.testing.assert_array_equal(offline[ngsim].to_numpy(),
                                      live.column(canonical).to_numpy(), err_msg=ngsim)
    # Speeds: rounded to 0.01 ft/s in both; the FCD file holds fewer digits than TraCI.
    np.testing.assert_allclose(offline["v_Vel"].to_numpy() * FEET,
                               live.column("speed").to_numpy(), atol=0.011 * FEET)
    # Positions differ by two independent draws of the same tracking noise (0.22 m lateral,
    # amplitude spread per vehicle: over a few dozen vehicles the std itself is noisy).
    difference = offline["Local_X"].to_numpy() * FEET - live.column("local_x").to_numpy()
    assert abs(np.median(difference)) < 0.1
    assert 0.1 < np.median(np.abs(difference)) < 0.4
