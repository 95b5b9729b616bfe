import numpy as np
import pytest

from laneintent.data.sites import (
    I80_MERGE_SPAN,
    US101_AUX_SPAN,
    SiteGeometry,
    ngsim_geometry,
    sim_geometry,
)
from laneintent.errors import DataError


@pytest.mark.parametrize("make", [ngsim_geometry, sim_geometry])
def test_lane_ids_follow_ngsim_numbering(make) -> None:
    assert make("us101").lane_ids == (1, 2, 3, 4, 5, 6, 7, 8)
    assert make("us101").interim_lanes == {7, 8}
    assert make("i80").lane_ids == (1, 2, 3, 4, 5, 6, 7)
    assert make("i80").interim_lanes == {7}


def test_authors_borders_are_used_for_real_data() -> None:
    table = ngsim_geometry("i80").lane_table()
    assert table["left"][1] == 0.03
    assert table["right"][6] == 22.64
    assert table["width"][3] == pytest.approx(10.97 - 7.35)


def test_sim_lanes_are_uniform() -> None:
    us101 = sim_geometry("us101")
    widths = [us101.lane(k).width for k in range(1, 9)]
    assert widths == pytest.approx([3.35] * 8)
    assert us101.lane(1).left == 0.55


def test_neighbours_by_shared_border() -> None:
    us101 = sim_geometry("us101")
    assert us101.neighbours(3, "left") == (2,)
    assert us101.neighbours(1, "left") == ()
    assert us101.neighbours(6, "right") == (7, 8)
    assert us101.neighbours(7, "left") == (6,)


def test_right_lane_exists_only_where_auxiliary_or_ramp_lane_runs() -> None:
    us101 = sim_geometry("us101")
    y = np.array([100.0, 300.0, 500.0])
    assert us101.neighbour_exists(np.full(3, 5), y, "right").tolist() == [False, True, False]
    assert us101.neighbour_exists(np.full(3, 4), y, "right").tolist() == [True, True, True]
    assert us101.neighbour_exists(np.full(3, 1), y, "left").tolist() == [False, False, False]
    i80 = ngsim_geometry("i80")
    y = np.array([I80_MERGE_SPAN[0], I80_MERGE_SPAN[1] + 1.0])
    assert i80.neighbour_exists(np.full(2, 6), y, "right").tolist() == [True, False]
    assert US101_AUX_SPAN[0] < 300.0 < US101_AUX_SPAN[1]


def test_json_round_trip(tmp_path) -> None:
    geometry = ngsim_geometry("us101")
    geometry.to_json(tmp_path / "geometry.json")
    assert SiteGeometry.from_json(tmp_path / "geometry.json") == geometry


def test_bad_geometry_file_is_a_data_error(tmp_path) -> None:
    (tmp_path / "g.json").write_text('{"site": "x"}')
    with pytest.raises(DataError, match=r"g\.json: not a site geometry"):
        SiteGeometry.from_json(tmp_path / "g.json")
