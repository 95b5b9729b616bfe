"""The pipeline test's big highD scene is plausible as written: no tailgating or overlap in a
lane, 15-25 s tracks, both directions of change on every carriageway, a few trucks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from tests.data.sources.highd.big_scene import build_scene, min_gap_m, write_big_scene


def test_min_gap_is_a_time_gap_of_0_6_s_or_5_m() -> None:
    assert np.allclose(min_gap_m(np.array([0.0, 8.0, 20.0, 30.0])), [5.0, 5.0, 12.0, 18.0])


def test_big_scene_as_written_by_the_writer(tmp_path: Path) -> None:
    planned = write_big_scene(tmp_path, (1, 2))
    assert 150 <= sum(t["vehicles"] for t in planned.values()) <= 300
    for name, truth in planned.items():
        assert truth["left"] > 0 and truth["right"] > 0, name
    changes = sum(t["left"] + t["right"] for t in planned.values())
    assert 0.15 <= changes / sum(t["vehicles"] for t in planned.values()) <= 0.25
    for recording_id in (1, 2):
        tracks = pd.read_csv(tmp_path / f"{recording_id:02d}_tracks.csv")
        meta = pd.read_csv(tmp_path / f"{recording_id:02d}_tracksMeta.csv")
        followers = tracks[tracks["precedingId"] != 0]
        # dhw: the writer's front-to-rear gap to the vehicle ahead in the same laneId.
        assert followers["dhw"].min() >= 5.0
        assert (followers["dhw"] >= 0.6 * followers["xVelocity"].abs() - 0.01).all()
        seconds = meta["numFrames"] / 25.0
        assert seconds.min() >= 15.0 and seconds.max() <= 25.0
        for direction, carriageway in ((1, "upper"), (2, "lower")):
            mine = meta[meta["drivingDirection"] == direction]
            truth = planned[f"{recording_id:02d}_{carriageway}"]
            assert len(mine) == truth["vehicles"]
            assert mine["numLaneChanges"].sum() == truth["left"] + truth["right"]
        assert (meta["class"] == "Truck").sum() >= 1


def test_big_scene_is_deterministic() -> None:
    first, again = build_scene(2, seed=3), build_scene(2, seed=3)
    assert len(first.vehicles) == len(again.vehicles)
    assert all(np.array_equal(a.vehicle.local_x, b.vehicle.local_x)
               for a, b in zip(first.vehicles, again.vehicles, strict=True))
    assert build_scene(2, seed=4).changes != first.changes
