"""A tiny recorded SUMO scene shared by the live tests (run once per session)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from laneintent.config import DownloadConfig, SimConfig
from laneintent.data.sites import sim_geometry
from laneintent.data.sources.sim import scene_command
from laneintent.live.loop import scene_steps
from laneintent.live.scene import SumoScene
from laneintent.live.tracking import LiveTracks, StepRows

TINY_SIM = dataclasses.replace(DownloadConfig().sim, warmup_s=30.0, duration_s=25.0)
"""The default simulation, shortened: 30 s warm-up, 25 s recorded (heavy us101 recording)."""


@dataclasses.dataclass(frozen=True)
class RecordedScene:
    sim: SimConfig
    steps: list[StepRows]


@pytest.fixture(scope="session")
def tiny_scene(tmp_path_factory: pytest.TempPathFactory) -> RecordedScene:
    """The rows of the tiny scene, frame by frame, as the live loop sees them."""
    workdir: Path = tmp_path_factory.mktemp("scene")
    command, noise_seed = scene_command("us101", TINY_SIM, seed=0, index=2, workdir=workdir)
    tracks = LiveTracks(sim_geometry("us101"), TINY_SIM, noise_seed)
    with SumoScene(command) as scene:
        steps = [rows for rows, _ in scene_steps(scene, tracks, TINY_SIM.warmup_s,
                                                 TINY_SIM.duration_s)]
    return RecordedScene(TINY_SIM, steps)
