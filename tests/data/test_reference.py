"""The shipped real reference sample parses through the NGSIM path with the expected content."""

from __future__ import annotations

import dataclasses
import gzip

import numpy as np
import pytest

from laneintent.config import PreprocessConfig
from laneintent.data.reference import (
    load_reference_sample,
    reference_geometry,
    reference_sample_path,
)
from laneintent.data.stats import trajectory_figures
from laneintent.experiments.transfer import reference_windows


@pytest.fixture(scope="module")
def sample():
    return load_reference_sample()


def test_sample_has_the_documented_rows_vehicles_and_lane_changes(sample) -> None:
    # Figures from shared/real/README.md, measured there independently of this code.
    table = sample.table
    assert table.num_rows == 16_443
    assert len(np.unique(table.column("vehicle_id").to_numpy())) == 288
    figures = trajectory_figures(table, reference_geometry())
    assert (figures["lane_changes_left"], figures["lane_changes_right"]) == (20, 15)
    assert figures["speed_mean_m_s"] == pytest.approx(14.7, abs=0.05)
    assert sample.repairs == {"duplicate_rows_dropped": 0}
    # Feet became metres: US-101's five mainline lanes span ~17 m, not ~55.
    x = table.column("local_x").to_numpy()
    assert 0.0 < np.median(x) < 20.0


def test_sample_windows_match_the_documented_counts(sample) -> None:
    # shared/real/README.md: 629 windows at lk_stride_frames=1 (50 LCL, 482 LK, 97 LCR).
    config = dataclasses.replace(PreprocessConfig(), lk_stride_frames=1, lk_keep=0.5)
    windows = reference_windows(sample.table, reference_geometry(), config, seed=0)
    assert windows.class_counts() == {"LCL": 50, "LK": 482, "LCR": 97}
    # Every LK window is kept whatever lk_keep says, and no vehicle is held out by a split.
    assert len(np.unique(windows.vehicles)) == 96
    assert set(np.unique(windows.sites)) == {"us101"}


def test_sample_file_is_plain_ngsim_text_in_feet() -> None:
    with gzip.open(reference_sample_path(), "rt") as handle:
        first = handle.readline().split()
    assert len(first) == 18
    assert float(first[5]) > 100  # Local_Y in feet


def test_another_file_can_be_given(tmp_path, sample) -> None:
    with gzip.open(reference_sample_path(), "rt") as handle:
        lines = handle.read().splitlines()[:500]
    path = tmp_path / "mine.txt"
    path.write_text("\n".join(lines) + "\n")
    other = load_reference_sample(path)
    assert other.table.num_rows == 500
    assert other.recording == "excerpt"
