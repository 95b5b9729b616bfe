"""Per-vehicle ring buffer of the history the windows need, and the windows built from it.

Each step writes one row per vehicle in the section into its ring of the vehicle's last ``L``
rows; nothing is ever rebuilt from the whole recording. The windows of the vehicles present at
frame ``t`` are then built by the one window builder of the project
(:class:`~laneintent.data.windows.index.TrajectoryIndex` and
:func:`~laneintent.data.windows.features.build_rows`) over a small trajectory table: the rings'
rows of exactly those vehicles.

Why this equals ``preprocess`` on the whole recorded trajectory: surrounding vehicles are
chosen among the vehicles with a row at ``t`` (so vehicles that left do not matter), every other
quantity of a window is a function of the rows of the target and surrounding vehicles within
the window's frames (at most ``(T - 1) * downsample + 1`` rows per vehicle), and the state of
a row depends on at most ``window - 1`` *rows* before it (the backward difference of the lateral
velocity on one, across a tracking gap too; the causal Savitzky-Golay fit on ``window - 1``).
:func:`history_length` is that bound. A window is built only where the target has
``history_frames`` frames up to ``t`` (:meth:`TrajectoryIndex.history_complete`, the condition
of the labelled windows).

One exception, a look-ahead of ``preprocess`` that no live loop can have: the first row of a
track takes the *forward* difference to its second row as lateral velocity. A surrounding
vehicle whose track starts exactly at ``t`` has lateral velocity 0 here (one row), so that
slot's ``dy`` and ``dvy`` (``dy`` through the backward extrapolation) differ from ``preprocess``
(in a heavy us101 run about 3 windows in 10 000); from its second row on everything is equal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from laneintent.config import PreprocessConfig
from laneintent.data.sites import SiteGeometry
from laneintent.data.windows.features import Windows, build_rows
from laneintent.data.windows.index import TrajectoryIndex
from laneintent.live.slots import Slots
from laneintent.live.tracking import StepRows


def history_length(config: PreprocessConfig) -> int:
    """Rows a ring must hold so windows built from it equal those of the whole track."""
    oldest_step_back = (config.steps - 1) * config.downsample
    need = max(config.history_frames, oldest_step_back + 2)
    if config.smoothing.method == "savgol":
        need = max(need, oldest_step_back + config.smoothing.window + 1)
    return need


@dataclass(frozen=True)
class LiveWindows:
    """The windows of one frame: ``vehicle_id`` ``(n,)`` of their target vehicles, sorted, and
    the built :class:`~laneintent.data.windows.features.Windows`."""

    frame: int
    vehicle_id: np.ndarray
    windows: Windows

    def __len__(self) -> int:
        return len(self.vehicle_id)


class HistoryBuffer:
    """Rings of the last :func:`history_length` rows per vehicle (grown as vehicles appear).

    ``site`` / ``recording`` name the rows (error messages of the window builder).
    """

    _COLUMNS = (("local_x", np.float64), ("local_y", np.float64), ("speed", np.float32),
                ("lane_id", np.int8), ("v_class", np.int8))

    def __init__(self, geometry: SiteGeometry, config: PreprocessConfig, site: str,
                 recording: str) -> None:
        self.geometry = geometry
        self.config = config
        self.length = history_length(config)
        self.site = site
        self.recording = recording
        self._frame = np.zeros((0, self.length), dtype=np.int64)
        self._data = {name: np.zeros((0, self.length), dtype=dtype)
                      for name, dtype in self._COLUMNS}
        self._count = np.zeros(0, dtype=np.int64)
        self._slots = Slots()
        self._present = np.zeros(0, dtype=np.int64)
        self._present_slots = np.zeros(0, dtype=np.int64)
        self._last_frame: int | None = None

    def _grow(self, size: int) -> None:
        old = len(self._count)
        if size <= old:
            return
        new = max(size, 2 * old, 64)
        pad = ((0, new - old), (0, 0))
        self._frame = np.pad(self._frame, pad)
        self._data = {name: np.pad(values, pad) for name, values in self._data.items()}
        self._count = np.pad(self._count, (0, new - old))

    def push(self, rows: StepRows) -> None:
        """Store one frame's rows (frames must increase from push to push)."""
        if self._last_frame is not None and rows.frame <= self._last_frame:
            raise ValueError(f"frame {rows.frame} pushed after frame {self._last_frame}")
        self._last_frame = rows.frame
        vehicle = np.asarray(rows.vehicle_id, dtype=np.int64)
        if len(vehicle) > 1 and np.any(np.diff(vehicle) <= 0):
            raise ValueError(f"frame {rows.frame}: rows must be sorted by distinct vehicle ids")
        slot = self._slots(vehicle)
        self._grow(len(self._slots))
        position = self._count[slot] % self.length
        self._frame[slot, position] = rows.frame
        for name, _ in self._COLUMNS:
            self._data[name][slot, position] = getattr(rows, name)
        self._count[slot] += 1
        self._present = vehicle
        self._present_slots = slot

    def table(self) -> pa.Table:
        """The rings' rows of the vehicles of the last frame, sorted by (vehicle, frame): the
        columns :class:`TrajectoryIndex` reads."""
        if self._last_frame is None or len(self._present) == 0:
            raise ValueError("no vehicles in the buffer")
        vehicle, slot = self._present, self._present_slots
        length = self.length
        count = self._count[slot]
        # Ring positions from the oldest to the newest row of each vehicle: (n, L).
        k = np.arange(length)[None, :]
        positions = (count[:, None] - length + k) % length
        valid = k >= length - count[:, None]
        take = (slot[:, None], positions)
        n_rows = int(valid.sum())
        arrays = {
            "site": pa.array([self.site]).take(np.zeros(n_rows, dtype=np.int64)),
            "recording": pa.array([self.recording]).take(np.zeros(n_rows, dtype=np.int64)),
            "vehicle_id": np.broadcast_to(vehicle[:, None], valid.shape)[valid].astype(
                np.int32),
            "frame": self._frame[take][valid].astype(np.int32),
        }
        for name, _ in self._COLUMNS:
            arrays[name] = self._data[name][take][valid]
        return pa.Table.from_pydict(arrays)

    def windows(self) -> LiveWindows | None:
        """Windows of every vehicle of the last frame with a full history (None: no vehicle).

        Built by the ``preprocess`` code over :meth:`table` (module docstring).
        """
        if self._last_frame is None or len(self._present) == 0:
            return None
        index = TrajectoryIndex(self.table(), self.geometry, self.config.smoothing)
        last_rows = index.track_stop - 1
        complete = index.history_complete(last_rows, self.config.history_frames)
        rows = last_rows[complete]
        return LiveWindows(frame=self._last_frame, vehicle_id=index.vehicle[rows].astype(
            np.int64), windows=build_rows(index, rows, self.config))
