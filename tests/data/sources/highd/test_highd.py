"""The highD source: conventions, the scene round trip through the writer, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from laneintent.data.lanechanges import find_lane_changes
from laneintent.data.sources.highd import read_highd, selected_recordings
from laneintent.data.sources.highd.convert import (
    canonical_borders,
    highd_lane_ids,
    resample_10hz,
)
from laneintent.data.sources.highd.files import RecordingMeta
from laneintent.data.sources.highd.writer import SceneVehicle, write_highd
from laneintent.errors import DataError
from tests.data.sources.highd.scene import EXPECTED_CHANGES, SCENE, write_scene


def meta(upper: tuple[float, ...], lower: tuple[float, ...]) -> RecordingMeta:
    return RecordingMeta(1, 25.0, 100.0, 1, upper, lower)


def test_lane_numbering_three_and_two_lanes_per_direction() -> None:
    three = meta((8.0, 11.75, 15.5, 19.25), (21.5, 25.25, 29.0, 32.75))
    # Upper: highD lanes 2, 3, 4 from the top; lane 4 is next to the median: canonical 1.
    assert highd_lane_ids(three, 1).tolist() == [4, 3, 2]
    assert highd_lane_ids(three, 2).tolist() == [6, 7, 8]
    assert canonical_borders(three, 1) == (0.0, 3.75, 7.5, 11.25)
    two = meta((10.0, 13.5, 17.0), (20.0, 23.6, 27.0))
    assert highd_lane_ids(two, 1).tolist() == [3, 2]
    assert highd_lane_ids(two, 2).tolist() == [5, 6]
    assert canonical_borders(two, 2) == (0.0, 3.6, 7.0)


def test_resample_10hz_instants_and_weights() -> None:
    # One track over highD frames 3..10 (0.12 .. 0.40 s): 10 Hz instants 0.2, 0.3, 0.4 s.
    ids = np.full(8, 7)
    frames = np.arange(3, 11)
    res = resample_10hz(ids, frames, 25.0)
    assert res.frame.tolist() == [2, 3, 4]
    # 0.2 s = frame 5 (row 2); 0.3 s = frame 7.5 (rows 4, 5 halfway); 0.4 s = frame 10 (row 7).
    assert res.linear(frames.astype(float)).tolist() == pytest.approx([5.0, 7.5, 10.0])
    assert res.previous(frames).tolist() == [5, 7, 10]
    # A track that spans a single instant is left out.
    assert len(resample_10hz(np.full(2, 1), np.array([6, 7]), 25.0).frame) == 0


@pytest.fixture(scope="module")
def scene_recordings(tmp_path_factory: pytest.TempPathFactory) -> dict[str, object]:
    directory = tmp_path_factory.mktemp("highd")
    write_scene(directory)
    return {rec.recording: rec for rec in read_highd(directory, [1])}


def test_scene_round_trip_positions_within_5_cm(scene_recordings: dict) -> None:
    assert list(scene_recordings) == ["01_upper", "01_lower"]
    for truth in SCENE:
        name = "01_upper" if truth.direction == 1 else "01_lower"
        table = scene_recordings[name].table.to_pandas()
        rows = table[table.vehicle_id == truth.vehicle_id]
        t = rows.frame.to_numpy() / 10.0
        first, last = truth.first_frame / 25, (truth.first_frame + truth.frames - 1) / 25
        assert rows.frame.iloc[0] == np.ceil(first * 10 - 1e-9)
        assert rows.frame.iloc[-1] == np.floor(last * 10 + 1e-9)
        assert np.all(np.diff(rows.frame) == 1)
        assert np.abs(rows.local_y - truth.local_y(t)).max() < 0.05
        assert np.abs(rows.local_x - truth.local_x(t)).max() < 0.05
        assert np.abs(rows.speed - truth.speed).max() < 0.05
        assert rows.length.iloc[0] == pytest.approx(truth.length)
        assert rows.width.iloc[0] == pytest.approx(truth.width)
        assert set(rows.v_class) == {3 if truth.vehicle_class == "Truck" else 2}
        assert rows.global_time.tolist() == (rows.frame * 100).tolist()


def test_scene_round_trip_lane_changes_exactly(scene_recordings: dict) -> None:
    for name, expected in EXPECTED_CHANGES.items():
        rec = scene_recordings[name]
        table = rec.table
        events = find_lane_changes(table["vehicle_id"].to_numpy(), table["frame"].to_numpy(),
                                   table["lane_id"].to_numpy(), rec.geometry.interim_lanes)
        found = list(zip(events.vehicle_id.tolist(), events.frame.tolist(),
                         events.from_lane.tolist(), events.to_lane.tolist(),
                         events.direction.tolist(), strict=True))
        assert found == expected


def test_geometry_per_carriageway(scene_recordings: dict) -> None:
    for rec in scene_recordings.values():
        g = rec.geometry
        assert g.site == "highd" and g.lane_ids == (1, 2, 3)
        assert [(lane.left, lane.right) for lane in g.lanes] == [(0.0, 3.75), (3.75, 7.5),
                                                                  (7.5, 11.25)]
        assert g.neighbours(1, "left") == () and g.neighbours(1, "right") == (2,)
        assert g.length == pytest.approx(np.ceil(rec.table["local_y"].to_numpy().max() * 10)
                                         / 10)


def test_preceding_and_following_after_resampling(scene_recordings: dict) -> None:
    lower = scene_recordings["01_lower"].table.to_pandas().set_index(["vehicle_id", "frame"])
    # 5.0 s: vehicle 2 drives 42.4 m ahead of vehicle 1 in lane 2 (60 + 100 vs 20 + 97.6).
    assert lower.loc[(1, 50), "preceding"] == 2
    assert lower.loc[(1, 50), "space_headway"] == pytest.approx(42.4, abs=0.05)
    assert lower.loc[(1, 50), "time_headway"] == pytest.approx(42.4 / 20, abs=0.01)
    assert lower.loc[(2, 50), "following"] == 1 and lower.loc[(2, 50), "preceding"] == 0
    # 10.0 s: vehicle 1 is in lane 1 now, ahead of the truck (3) that has not yet left it.
    assert lower.loc[(1, 100), "preceding"] == 0 and lower.loc[(1, 100), "following"] == 3
    assert lower.loc[(3, 100), "preceding"] == 1
    assert lower.loc[(3, 100), "space_headway"] == pytest.approx(
        (20 + 20 * (10 - 0.12)) - (30 + 18 * (10 - 0.4)), abs=0.05)


def test_preceding_without_a_row_at_that_frame_becomes_zero(tmp_path: Path) -> None:
    # Vehicle 2 (ahead) ends at highD frame 101 (4.04 s): its last 10 Hz row is frame 40, so
    # vehicle 1's preceding at 4.1 s, still 2 at highD frame 100, is 0.
    frames_1, frames_2 = np.arange(0, 200), np.arange(0, 102)
    vehicles = [SceneVehicle(1, 2, frames_1, 10 + 0.8 * frames_1, np.full(200, 1.75)),
                SceneVehicle(2, 2, frames_2, 4.5 + 100 + 0.8 * frames_2, np.full(102, 1.75)),
                SceneVehicle(3, 1, frames_1, 4.5 + 0.8 * frames_1, np.full(200, 1.75))]
    write_highd(tmp_path, 2, vehicles, upper_markings=(5.0, 8.5), lower_markings=(10.0, 13.5),
                road_length=400.0)
    lower = next(r for r in read_highd(tmp_path) if r.recording == "02_lower").table.to_pandas()
    own = lower[lower.vehicle_id == 1].set_index("frame")
    assert own.loc[40, "preceding"] == 2 and own.loc[41, "preceding"] == 0
    assert own.loc[41, "space_headway"] == 0.0 and own.loc[41, "time_headway"] == 0.0


def test_writer_refuses_a_scene_that_would_not_round_trip(tmp_path: Path) -> None:
    frames = np.arange(0, 50)
    vehicles = [SceneVehicle(1, 1, frames, 20 + frames * 1.0, np.full(50, 1.75))]
    with pytest.raises(ValueError, match="not road_length"):
        write_highd(tmp_path, 1, vehicles, upper_markings=(5.0, 8.5),
                    lower_markings=(10.0, 13.5), road_length=400.0)


# ---------------------------------------------------------------------------------------------
# bad input


def edit_csv(path: Path, change) -> None:
    frame = pd.read_csv(path, dtype=str, keep_default_na=False)
    frame = change(frame)
    frame.to_csv(path, index=False)


def read_all(directory: Path) -> list:
    return list(read_highd(directory, "all"))


def set_cell(column: str, row: int, value: str):
    def change(frame: pd.DataFrame) -> pd.DataFrame:
        frame.loc[row, column] = value
        return frame
    return change


BAD_INPUT = [
    # (file kind, change, expected message after the file's path, or after the directory
    # where it starts with another file's name)
    ("tracks", lambda f: f.rename(columns={"laneId": "lane"}),
     "row 1, column 'lane': unknown column (not a highD tracks column"),
    ("tracksMeta", lambda f: f.drop(columns=["class"]),
     "row 1, column 'class': missing column(s) ['class']"),
    ("tracks", set_cell("x", 5, "abc"), "row 7, column 'x': not a number"),
    ("tracks", set_cell("laneId", 3, "2.5"), "row 5, column 'laneId': not an integer (2.5)"),
    # Row 400 is vehicle 2's frame 50: dropping it makes its frames jump.
    ("tracks", lambda f: f.drop(index=400), "row 402, column 'frame': frame of vehicle 2 "
                                            "jumps from 49 to 51"),
    # Reported in the tracks file, at vehicle 2's first row.
    ("tracksMeta", lambda f: f.drop(index=1), "01_tracks.csv, row 352, column 'id': vehicle "
                                              "id 2 is not in 01_tracksMeta.csv"),
    ("tracksMeta", lambda f: pd.concat([f, f.iloc[[0]].assign(id="99")]),
     "row 8, column 'id': vehicle id 99 has no rows in 01_tracks.csv"),
    ("recordingMeta", set_cell("id", 0, "7"), "row 2, column 'id': id 7 in the file of "
                                              "recording 1"),
    ("tracksMeta", set_cell("class", 2, "Bus"),
     "row 4, column 'class': unknown vehicle class 'Bus' (expected Car or Truck)"),
    ("tracksMeta", set_cell("numFrames", 0, "351"),
     "row 2, column 'numFrames': vehicle 1: 351, but its track in 01_tracks.csv has 350"),
    ("recordingMeta", set_cell("frameRate", 0, "50"),
     "row 2, column 'frameRate': frame rate 50 Hz is inconsistent with the tracks: positions "
     "advance as at 25 Hz"),
    ("recordingMeta", set_cell("frameRate", 0, "10"),
     "row 2, column 'frameRate': frame rate 10 Hz is inconsistent with the tracks: their last "
     "frame 359 is 35.9 s"),
    ("recordingMeta", set_cell("lowerLaneMarkings", 0, "21.5;x"),
     "row 2, column 'lowerLaneMarkings': lane markings '21.5;x'"),
    # Vehicle 4 drives the upper carriageway, towards -x: a positive xVelocity is backwards.
    ("tracks", set_cell("xVelocity", 1050, "3.5"),
     "row 1052, column 'xVelocity': implausible value -3.5 m/s along the driving direction "
     "(plausible: -0.5 to 70; drivingDirection 1)"),
    ("tracks", set_cell("y", 0, "60"),
     "row 2, column 'y': implausible value 60.9 m (lateral centre y + height / 2) (plausible: "
     "16.5 to 37.75; drivingDirection 2)"),
    ("tracksMeta", set_cell("height", 0, "7"),
     "row 2, column 'height': implausible vehicle width 7 m (plausible: 0.3 to 5 m)"),
    # Vehicle 1 (lower carriageway) put on highD lane 3, an upper lane.
    ("tracks", set_cell("laneId", 0, "3"),
     "row 2, column 'laneId': laneId 3 is not a lane of drivingDirection 2 (its lanes by the "
     "lane markings: [6, 7, 8])"),
]


@pytest.mark.parametrize(("kind", "change", "message"), BAD_INPUT)
def test_bad_input_is_a_one_line_error_naming_file_row_column(tmp_path: Path, kind: str,
                                                               change, message: str) -> None:
    paths = write_scene(tmp_path)
    edit_csv(paths[kind], change)
    with pytest.raises(DataError) as info:
        read_all(tmp_path)
    text = str(info.value)
    assert "\n" not in text
    if message.startswith("01_"):
        assert text.startswith(f"{tmp_path}/{message}"), text
    else:
        assert text.startswith(f"{paths[kind]}, {message}"), text


def test_missing_file_of_a_recording_is_found_before_any_conversion(tmp_path: Path) -> None:
    write_scene(tmp_path, 1)
    paths = write_scene(tmp_path, 2)
    paths["tracksMeta"].unlink()
    with pytest.raises(DataError) as info:
        selected_recordings(tmp_path, "all")
    assert str(info.value) == (
        f"{paths['tracksMeta']}: missing file of highD recording 2 (a recording is "
        "02_tracks.csv, 02_tracksMeta.csv, 02_recordingMeta.csv; found 02_tracks.csv, "
        "02_recordingMeta.csv)")
    with pytest.raises(DataError, match=r"03_tracks\.csv: missing file of highD recording 3"):
        selected_recordings(tmp_path, [1, 3])
    assert selected_recordings(tmp_path, [1]) == [1]


def test_directory_without_recordings(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="no highD recordings"):
        selected_recordings(tmp_path, "all")
    with pytest.raises(DataError, match="not a directory"):
        selected_recordings(tmp_path / "nope", [1])


def test_standstill_noise_against_the_driving_direction_becomes_zero(tmp_path: Path) -> None:
    paths = write_scene(tmp_path)
    # Vehicle 4 (upper, towards -x), highD frames 0..2: a little positive xVelocity.
    edit_csv(paths["tracks"], lambda f: f.assign(xVelocity=f.xVelocity.where(
        ~f.index.isin([1050, 1051, 1052]), "0.2")))
    upper = next(r for r in read_highd(tmp_path) if r.recording == "01_upper")
    rows = upper.table.to_pandas().query("vehicle_id == 4")
    # 10 Hz frame 0 is highD frame 0: -0.2 m/s, clipped; frame 1 (highD 2.5) halfway between
    # -0.2 (frame 2) and 22 m/s (frame 3): 10.9 m/s.
    assert rows.speed.iloc[0] == 0.0 and rows.speed.iloc[1] == pytest.approx(10.9, abs=0.01)
    assert upper.repairs["negative_speeds_clipped"] == 1
