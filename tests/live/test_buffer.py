"""Ring-buffer windows equal the ``preprocess`` windows of the whole recorded trajectory."""

from __future__ import annotations

import numpy as np
import pyarrow as pa
import pytest

from laneintent.config import PreprocessConfig, SmoothingConfig
from laneintent.data.schema import FEATURE_NAMES, SV_SLOTS
from laneintent.data.windows.features import build_windows
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.live.buffer import HistoryBuffer, LiveWindows, history_length
from laneintent.live.tracking import StepRows, rows_from_table
from tests.data.windows.helpers import GEOMETRY, centre, scene, vehicle


def replay(table: pa.Table, config: PreprocessConfig) -> list[LiveWindows]:
    buffer = HistoryBuffer(GEOMETRY, config, "us101", "rec")
    built = []
    for rows in rows_from_table(table):
        if len(rows) == 0:
            continue
        buffer.push(rows)
        windows = buffer.windows()
        if windows is not None and len(windows):
            built.append(windows)
    return built


def first_row_svs(index: TrajectoryIndex, sv_ids: np.ndarray, frame: np.ndarray) -> np.ndarray:
    """``(n, 8)``: the slot's vehicle has its first row at the window's last frame."""
    first = dict(zip(index.track_vehicle.tolist(), index.track_first_frame.tolist(),
                     strict=True))
    return np.array([[sv >= 0 and first[int(sv)] == f for sv in row]
                     for row, f in zip(sv_ids, frame, strict=True)])


def assert_equal_to_preprocess(table: pa.Table, config: PreprocessConfig,
                               built: list[LiveWindows]) -> int:
    """Bitwise equality except the SV slots whose vehicle appears at the window's frame (the
    one look-ahead of ``preprocess``: a track's first lateral velocity is a forward
    difference); returns how many windows had such a slot."""
    index = TrajectoryIndex(table, GEOMETRY, config.smoothing)
    vehicle_id = np.concatenate([w.vehicle_id for w in built])
    frame = np.concatenate([np.full(len(w), w.frame) for w in built])
    rows = np.arange(index.n_rows)
    complete = index.history_complete(rows, config.history_frames)
    # Exactly the vehicles and frames with a full history get a window.
    expected = sorted(zip(index.vehicle[complete].tolist(), index.frame[complete].tolist(),
                          strict=True))
    assert sorted(zip(vehicle_id.tolist(), frame.tolist(), strict=True)) == expected
    reference = build_windows(index, vehicle_id, frame, config)
    live_features = np.concatenate([w.windows.features for w in built])
    live_static = np.concatenate([w.windows.static for w in built])
    live_svs = np.concatenate([w.windows.sv_ids for w in built])
    assert np.array_equal(live_static, reference.static)
    assert np.array_equal(live_svs, reference.sv_ids)
    appears = first_row_svs(index, live_svs, frame)
    mask = np.zeros(live_features.shape, dtype=bool)
    for k, slot in enumerate(SV_SLOTS):
        for name in ("dy", "dvy"):
            mask[appears[:, k], :, FEATURE_NAMES.index(f"{slot}_{name}")] = True
    assert np.array_equal(live_features[~mask], reference.features[~mask])
    return int(appears.any(axis=1).sum())


def test_history_length_covers_the_oldest_step_and_its_velocity() -> None:
    assert history_length(PreprocessConfig()) == 40  # frames t-39 .. t
    assert history_length(PreprocessConfig(history_frames=20, downsample=4)) == 20
    savgol = PreprocessConfig(smoothing=SmoothingConfig(method="savgol", window=11, order=2))
    assert history_length(savgol) == 38 + 11 + 1


@pytest.mark.parametrize("smoothing", ["none", "savgol"])
def test_ring_windows_equal_preprocess_windows_of_a_hand_scene(smoothing: str) -> None:
    config = PreprocessConfig(smoothing=SmoothingConfig(method=smoothing))
    frames = np.arange(1, 121)
    drift = centre(3) + 0.02 * np.sin(frames / 7.0)
    change = np.clip((frames - 60) / 30.0, 0.0, 1.0)
    table = scene(
        # The target: keeps lane 3, then drifts into lane 4 (a change at frame ~75).
        vehicle(1, frames, np.where(change > 0.5, 4, 3),
                x=drift + change * (centre(4) - centre(3)), y0=200.0),
        # Leaves at frame 30 and comes back at frame 50 (a tracking gap).
        vehicle(2, np.r_[1:31, 50:121], 2, y0=210.0,
                x=centre(2) + 0.05 * np.cos(np.r_[1:31, 50:121] / 5.0)),
        # Enters beside the target at frame 70: its first row is a window's last frame.
        vehicle(3, np.arange(70, 121), 4, y0=205.0, x=centre(4) + 0.01 * np.arange(51)),
        # Enters at frame 90, ahead in the own lane; leaves at frame 110.
        vehicle(4, np.arange(90, 111), 3, y0=230.0),
        vehicle(5, frames, 3, y0=180.0, speed=10.5),
    )
    built = replay(table, config)
    with_new_sv = assert_equal_to_preprocess(table, config, built)
    # Vehicle 3 appears at frame 70 and vehicle 4 at frame 90 next to some target.
    assert with_new_sv >= 2


def test_an_sv_appearing_at_the_last_frame_has_no_lateral_velocity_yet() -> None:
    """Live, a vehicle's first row has no lateral velocity (0); preprocess takes the forward
    difference to its second row, which a live loop cannot know."""
    config = PreprocessConfig()
    frames = np.arange(1, 61)
    table = scene(vehicle(1, frames, 3, y0=200.0),
                  vehicle(2, np.arange(50, 61), 4, y0=201.0,
                          x=centre(4) + 0.1 * np.arange(11)))  # 1 m/s to the right
    built = {w.frame: w for w in replay(table, config)}
    at_50 = built[50]
    tv = int(np.flatnonzero(at_50.vehicle_id == 1)[0])
    slot = SV_SLOTS.index("right")
    assert at_50.windows.sv_ids[tv, slot] == 2
    dvy = at_50.windows.features[tv, -1, FEATURE_NAMES.index("right_dvy")]
    assert dvy == 0.0  # the target keeps its lane exactly: v_y 0
    index = TrajectoryIndex(table, GEOMETRY, config.smoothing)
    offline = build_windows(index, [1], [50], config)
    assert offline.features[0, -1, FEATURE_NAMES.index("right_dvy")] == pytest.approx(1.0)
    # One frame later both have the backward difference.
    at_51 = built[51]
    tv = int(np.flatnonzero(at_51.vehicle_id == 1)[0])
    assert at_51.windows.features[tv, -1, FEATURE_NAMES.index("right_dvy")] == pytest.approx(
        1.0)


def test_push_refuses_frames_out_of_order() -> None:
    buffer = HistoryBuffer(GEOMETRY, PreprocessConfig(), "us101", "rec")
    rows = StepRows(frame=5, vehicle_id=np.array([1]), local_x=np.array([5.0]),
                    local_y=np.array([100.0]), speed=np.array([10.0], np.float32),
                    acceleration=np.array([0.0], np.float32),
                    length=np.array([4.5], np.float32), width=np.array([1.8], np.float32),
                    v_class=np.array([2], np.int8), lane_id=np.array([2], np.int8),
                    true_x=np.array([5.0]), true_y=np.array([100.0]))
    buffer.push(rows)
    with pytest.raises(ValueError, match="frame 5 pushed after frame 5"):
        buffer.push(rows)
