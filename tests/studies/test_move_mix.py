"""``studies/move_mix.py``: move shares and their intervals, by hand."""

from __future__ import annotations

import pytest

from tests.studies.loader import load_study


@pytest.fixture(scope="module")
def study():
    return load_study("move_mix")


def test_wilson_interval_by_hand(study) -> None:
    # 24 of 86 at z = 1.96: p = 0.27907; centre (p + z^2 / 2n) / (1 + z^2 / n) and half-width
    # z sqrt(p(1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n), computed by hand: 0.19529 and 0.38175.
    low, high = study.wilson(24, 86)
    assert low == pytest.approx(0.19529, abs=1e-5) and high == pytest.approx(0.38175, abs=1e-5)
    assert study.wilson(0, 10)[0] == 0.0 and study.wilson(10, 10)[1] == pytest.approx(1.0)


def test_shares_count_the_auxiliary_lane_merges_and_left_changes(study) -> None:
    moves = {"5>6": 3, "6>5": 2, "4>3": 4, "3>4": 1, "2>1": 10}
    got = study.shares(moves)
    assert got["changes"] == 20
    assert got["auxiliary"] == pytest.approx(5 / 20)     # 5>6 and 6>5 touch lane 6
    assert got["merges_6_5"] == pytest.approx(2 / 20)
    assert got["left"] == pytest.approx(16 / 20)         # 6>5, 4>3, 2>1: to a lower lane id
    assert list(got["moves"]) == sorted(moves)


def test_a_lane_number_containing_6_is_not_the_auxiliary_lane(study) -> None:
    # "16>15" is not a move of lane 6 (the check splits the move, it does not search digits).
    got = study.shares({"16>15": 1, "1>2": 1})
    assert got["auxiliary"] == 0.0 and got["merges_6_5"] == 0.0 and got["left"] == 0.5


def test_a_directory_without_recordings_is_refused_naming_it(study, tmp_path) -> None:
    import typer

    (tmp_path / "us101").mkdir()
    with pytest.raises(typer.BadParameter, match="us101: no US-101 recordings"):
        study.recording_moves(tmp_path, (0.0, 287.1), 5)
