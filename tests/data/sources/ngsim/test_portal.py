"""Portal paging and its cache: short pages fetched again, stale or partial pages discarded."""

from __future__ import annotations

from pathlib import Path

import pytest

from laneintent.data.sources.ngsim import download_portal
from laneintent.errors import LaneintentError
from tests.data.sources.test_ngsim import FakePortal, check_recording, config_for


def test_page_arriving_short_is_fetched_again(tmp_path: Path, portal_data) -> None:
    periods, served = portal_data
    with FakePortal({"us-101": served}) as portal:
        portal.faults = {7: ["short", "short"]}
        recordings = list(download_portal("us101", config_for(portal.url, tmp_path)))
        assert portal.requests["page-7"] == 3
        for rec, expected in zip(recordings, periods, strict=True):
            check_recording(rec, expected)
        portal.faults = {0: ["short"] * 10}
        (tmp_path / "us101" / "page-0.csv").unlink()
        with pytest.raises(LaneintentError, match=r"the page at offset 0 keeps arriving short "
                                                  r"\(3 of 7 rows\)"):
            list(download_portal("us101", config_for(portal.url, tmp_path)))


def test_cache_of_another_page_size_is_not_reused(tmp_path: Path, portal_data) -> None:
    _, served = portal_data
    with FakePortal({"us-101": served}) as portal:
        list(download_portal("us101", config_for(portal.url, tmp_path)))
        portal.requests.clear()
        recordings = list(download_portal("us101", config_for(portal.url, tmp_path,
                                                              page_size=20)))
        assert portal.requests == {"count": 1, "page-0": 1, "page-20": 1}
        assert sorted(p.name for p in (tmp_path / "us101").iterdir()) == [
            "page-0.csv", "page-20.csv", "query.json"]
        assert len(recordings) == 3


def test_leftover_partial_page_is_removed(tmp_path: Path, portal_data) -> None:
    _, served = portal_data
    with FakePortal({"us-101": served}) as portal:
        config = config_for(portal.url, tmp_path)
        list(download_portal("us101", config))
        leftover = tmp_path / "us101" / ".page-7.csv.abc.tmp"
        leftover.write_text("half a page")
        (tmp_path / "us101" / "page-7.csv").unlink()
        portal.requests.clear()
        assert len(list(download_portal("us101", config))) == 3
        assert portal.requests == {"count": 1, "page-7": 1}
        assert not leftover.exists()
