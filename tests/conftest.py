"""Shared test helpers: tiny canonical trajectory tables built in code."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pyarrow as pa
import pytest
import torch

from laneintent.data.schema import TRAJECTORY_SCHEMA


def make_trajectories(rows: dict[str, np.ndarray | list], *, site: str = "us101",
                      recording: str = "0750am-0805am") -> pa.Table:
    """A canonical table from per-column values; unspecified columns get plausible constants."""
    n = len(next(iter(rows.values())))
    defaults: dict[str, object] = {
        "site": site, "recording": recording, "vehicle_id": 1, "frame": np.arange(1, n + 1),
        "global_time": 1118846979700 + 100 * np.arange(n), "local_x": 5.0, "local_y": 100.0,
        "length": 4.5, "width": 1.8, "v_class": 2, "speed": 20.0, "acceleration": 0.0,
        "lane_id": 2, "preceding": 0, "following": 0, "space_headway": 0.0, "time_headway": 0.0,
    }
    arrays = []
    for field in TRAJECTORY_SCHEMA:
        value = rows.get(field.name, defaults[field.name])
        if np.ndim(value) == 0:
            value = [value] * n
        arrays.append(pa.array(np.asarray(value).tolist(), type=field.type))
    return pa.Table.from_arrays(arrays, schema=TRAJECTORY_SCHEMA)


@pytest.fixture
def trajectories() -> type:
    """The :func:`make_trajectories` builder, as a fixture."""
    return make_trajectories


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread() -> Iterator[None]:
    """The test models are tiny: one intra-op thread is faster, and on a shared 2-core machine
    two threads spin-wait for each other (up to ~100x slower)."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(previous)
