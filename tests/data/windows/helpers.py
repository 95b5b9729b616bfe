"""Hand-built scenes shared by the window tests: vehicles, scenes, lookups by name."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
from hypothesis import strategies as st

from laneintent.config import PreprocessConfig
from laneintent.data.schema import FEATURE_NAMES, SV_SLOTS, validate_trajectories
from laneintent.data.sites import sim_geometry
from laneintent.data.windows.extract import extract_windows
from tests.conftest import make_trajectories

GEOMETRY = sim_geometry("us101")
WIDTH = 3.35
DT = 0.1
ALL_WINDOWS = PreprocessConfig(lk_keep=1.0, lk_stride_frames=1, workers=1)
"""Every LK window kept, so window sets are exactly predictable."""


def feature(name: str) -> int:
    return FEATURE_NAMES.index(name)


def slot(name: str) -> int:
    return SV_SLOTS.index(name)


def centre(lane: int) -> float:
    spec = GEOMETRY.lane(lane)
    return (spec.left + spec.right) / 2


def vehicle(vid: int, frames, lanes, *, x=None, y0: float = 200.0, speed=10.0,
            v_class: int = 2) -> dict[str, np.ndarray]:
    """Rows of one vehicle: ``lanes``/``x``/``speed`` per frame or constant; ``local_y`` from
    ``y0`` advancing ``speed`` m/s (so a constant speed keeps gaps between vehicles fixed)."""
    frames = np.asarray(frames, dtype=np.int64)
    lanes = np.broadcast_to(np.asarray(lanes), frames.shape).astype(np.int64)
    speed = np.broadcast_to(np.asarray(speed, dtype=float), frames.shape)
    if x is None:
        x = np.array([centre(int(lane)) for lane in lanes])
    x = np.broadcast_to(np.asarray(x, dtype=float), frames.shape)
    local_y = y0 + np.concatenate([[0.0], np.cumsum(speed[1:] * DT * np.diff(frames))])
    return {"vehicle_id": np.full(len(frames), vid), "frame": frames, "local_x": x,
            "local_y": local_y, "speed": speed, "lane_id": lanes,
            "v_class": np.full(len(frames), v_class)}


def scene(*vehicles: dict[str, np.ndarray], site: str = "us101",
          recording: str = "0750am-0805am") -> pa.Table:
    columns = {k: np.concatenate([v[k] for v in vehicles]) for k in vehicles[0]}
    order = np.lexsort((columns["frame"], columns["vehicle_id"]))
    columns = {k: v[order] for k, v in columns.items()}
    table = make_trajectories(columns, site=site, recording=recording)
    return validate_trajectories(table, "scene", GEOMETRY.lane_ids)


def windows_of(table: pa.Table, config: PreprocessConfig = ALL_WINDOWS, seed: int = 0):
    """The labelled window table of one recording (one chunk)."""
    return extract_windows(table, GEOMETRY, config, seed).table()


def features_of(table: pa.Table) -> np.ndarray:
    """``(N, T, 36)`` features of a binary-layout window table."""
    values = table.column("features").combine_chunks()
    return np.frombuffer(values.buffers()[1], "<f4").reshape(table.num_rows, 20, 36)


def frames_of(table: pa.Table, label: int) -> np.ndarray:
    mask = table.column("label_code").to_numpy() == label
    return table.column("frame").to_numpy()[mask]


def sv_scene(others: list[tuple[int, int, float]], tv_lane: int = 3) -> pa.Table:
    """TV 1 in ``tv_lane`` at 300 m; others (id, lane, offset m) at the same speed, 60 frames."""
    frames = range(60)
    vehicles = [vehicle(1, frames, tv_lane, y0=300.0)]
    vehicles += [vehicle(vid, frames, lane, y0=300.0 + offset) for vid, lane, offset in others]
    return scene(*vehicles)


FULL_SCENE = [
    (2, 3, 20.0), (3, 3, 50.0), (4, 3, -15.0), (5, 3, -40.0),   # own lane
    (6, 2, 3.0), (7, 2, 25.0), (8, 2, -10.0), (9, 2, 60.0),      # left lane
    (10, 4, -2.0), (11, 4, 4.0), (12, 4, -30.0),                  # right lane
]


@st.composite
def random_scenes(draw) -> pa.Table:
    """1-4 vehicles on mainline lanes 1-5, random lane sequences (flicker included)."""
    vehicles = []
    for vid in range(1, draw(st.integers(1, 4)) + 1):
        start = draw(st.integers(0, 30))
        lanes = [draw(st.integers(1, 5))]
        length = draw(st.integers(45, 160))
        while len(lanes) < length:
            run = draw(st.integers(1, 60))
            step = draw(st.sampled_from([-1, 1]))
            lanes += [int(np.clip(lanes[-1] + step, 1, 5))] * run
        lanes = np.array(lanes[:length])
        vehicles.append(vehicle(vid, np.arange(start, start + length), lanes,
                                y0=200.0 + 8 * vid))
    return scene(*vehicles)
