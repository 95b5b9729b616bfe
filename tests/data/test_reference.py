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


def test_raw_rows_have_the_documented_rows_vehicles_and_frames() -> None:
    from laneintent.data.reference import load_raw_rows, raw_rows_path

    raw = load_raw_rows()
    table = raw.table
    # shared provenance: 8 vehicles, 3,475 rows, frames 5680-6326, lanes 4-8 appear.
    assert table.num_rows == 3475 and raw.repairs == {"duplicate_rows_dropped": 0}
    assert sorted(np.unique(table.column("vehicle_id").to_numpy())) == [
        1974, 1991, 1996, 2000, 2006, 2007, 2015, 2036]
    frame = table.column("frame").to_numpy()
    assert (frame.min(), frame.max()) == (5680, 6326)
    assert set(np.unique(table.column("lane_id").to_numpy())) <= {4, 5, 6, 7, 8}
    with gzip.open(raw_rows_path(), "rt") as handle:
        assert handle.readline().startswith("Vehicle_ID,Frame_ID,Total_Frames,Global_Time")


def test_the_fitted_noise_against_the_raw_rows_targets(sample) -> None:
    # The fit of studies/raw_noise_fit.py, on the shipped files: raw rows' lane keepers
    # |v_y| p50 0.107 / p90 0.506 m/s (as measured independently by the rows' provenance),
    # v_y autocorrelation 0.90 at 0.1 s. The sample is already rougher per frame than the raw
    # rows (p50 0.140, r 0.62), so added noise cannot bring it closer: the fitted noise leaves
    # the sample within 2 % of clean, its p90 within 10 % of raw's and its p50 within 35 %;
    # the heavy stress test is 5 times raw's p50.
    from laneintent.config import TransferConfig
    from laneintent.data.reference import load_raw_rows
    from laneintent.evaluation.fidelity.noise import table_lateral_noise
    from laneintent.experiments.transfer import with_added_noise

    config = TransferConfig()
    raw = table_lateral_noise(load_raw_rows().table)
    assert raw["abs_v_y"]["p50"] == pytest.approx(0.107, abs=0.001)
    assert raw["abs_v_y"]["p90"] == pytest.approx(0.506, abs=0.001)
    assert raw["autocorrelation"][0] == pytest.approx(0.90, abs=0.005)
    clean = table_lateral_noise(sample.table)
    for seed in range(3):
        fitted = table_lateral_noise(with_added_noise(sample.table, config.added_noise, seed))
        assert fitted["abs_v_y"]["p50"] == pytest.approx(clean["abs_v_y"]["p50"], rel=0.02)
        assert fitted["abs_v_y"]["p90"] == pytest.approx(raw["abs_v_y"]["p90"], rel=0.10)
        assert fitted["abs_v_y"]["p50"] == pytest.approx(raw["abs_v_y"]["p50"], rel=0.35)
        heavy = table_lateral_noise(with_added_noise(sample.table, config.heavy_noise, seed))
        assert heavy["abs_v_y"]["p50"] > 4.5 * raw["abs_v_y"]["p50"]
        assert heavy["autocorrelation"][0] < 0 < raw["autocorrelation"][0]
