"""Recordings inside the per-site zips, nested zips included."""

from __future__ import annotations

from pathlib import Path

import pytest

from laneintent.data.sources.ngsim import read_local
from laneintent.errors import DataError
from tests.data.sources.test_ngsim import I80, check_recording, write_i80_texts, zip_bytes


def test_local_site_zip_with_nested_zip(tmp_path: Path) -> None:
    texts = tmp_path / "texts"
    expected = write_i80_texts(texts)
    inner = zip_bytes({"trajectories-0515-0530.txt":
                       (texts / "trajectories-0515-0530.txt").read_bytes()})
    members = {
        f"I-80-Emeryville-CA/vehicle-trajectory-data/{r}/trajectories-{r}.txt":
            (texts / f"trajectories-{r}.txt").read_bytes() for r in ("0400-0415", "0500-0515")}
    members["I-80-Emeryville-CA/vehicle-trajectory-data/0515pm-0530pm.zip"] = inner
    members["I-80-Emeryville-CA/README.txt"] = b"readme"
    site_zip = tmp_path / "downloads" / "I-80-Emeryville-CA.zip"
    site_zip.parent.mkdir()
    site_zip.write_bytes(zip_bytes(members))
    recordings = list(read_local(site_zip.parent, "i80"))
    assert [r.recording for r in recordings] == list(I80)
    for rec in recordings:
        check_recording(rec, expected[rec.recording])
    # Nothing for the other site in there.
    with pytest.raises(DataError, match=r"nothing for us101 here: expected "
                                        r"trajectories-0750am-0805am.txt"):
        list(read_local(site_zip.parent, "us101"))


def test_bad_value_inside_a_zip_names_the_member_and_line(tmp_path: Path) -> None:
    texts = tmp_path / "texts"
    write_i80_texts(texts)
    lines = (texts / "trajectories-0400-0415.txt").read_text().splitlines()
    lines[4] = lines[4].replace(" 6.5 ", " wide ", 1)
    member = "I-80/trajectories-0400-0415.txt"
    site_zip = tmp_path / "I-80-Emeryville-CA.zip"
    site_zip.write_bytes(zip_bytes({member: ("\n".join(lines) + "\n").encode()}))
    with pytest.raises(DataError) as info:
        list(read_local(site_zip, "i80"))
    assert str(info.value) == (f"{site_zip}:{member}, row 5, column 'v_Width': not a number: "
                               "'wide'")
