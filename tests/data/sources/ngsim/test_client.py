"""The portal's HTTP client: retries with backoff, errors that are not retried."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from laneintent.data.sources.ngsim import PortalClient, download_portal
from laneintent.errors import LaneintentError
from tests.data.sources.test_ngsim import FakePortal, config_for


def test_persistent_503_gives_up_after_max_retries(tmp_path: Path, portal_data) -> None:
    _, served = portal_data
    with FakePortal({"us-101": served}) as portal:
        portal.faults = {7: ["503"] * 10}
        sleeps: list[float] = []
        config = config_for(portal.url, tmp_path, max_retries=3, backoff_s=0.5)
        with pytest.raises(LaneintentError) as info:
            list(download_portal("us101", config, PortalClient(config, sleep=sleeps.append)))
        assert str(info.value) == (f"giving up on {portal.url}/resource/8ect-6jqj.csv after 4 "
                                   "attempts: HTTP 503")
        assert sleeps == [0.5, 1.0, 2.0]  # exponential backoff
        assert portal.requests["page-7"] == 4
        assert not (tmp_path / "us101" / "page-7.csv").exists()
        assert not list((tmp_path / "us101").glob(".page-*"))  # no partial page left


def test_http_client_error_is_not_retried(tmp_path: Path, portal_data) -> None:
    _, served = portal_data
    with FakePortal({"i-80": served}) as portal:
        sleeps: list[float] = []
        config = config_for(portal.url, tmp_path)
        with pytest.raises(LaneintentError, match=r"portal answered HTTP 400 for .*bad query"):
            list(download_portal("us101", config, PortalClient(config, sleep=sleeps.append)))
        assert sleeps == []


def test_unreachable_portal_is_one_line_error_without_retries(tmp_path: Path) -> None:
    with socket.socket() as probe:  # a port that was free a moment ago: nothing listens
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    url = f"http://127.0.0.1:{port}"
    sleeps: list[float] = []
    config = config_for(url, tmp_path, backoff_s=30.0)
    with pytest.raises(LaneintentError) as info:
        list(download_portal("us101", config, PortalClient(config, sleep=sleeps.append)))
    message = str(info.value)
    assert message.startswith(f"cannot reach {url}/resource/8ect-6jqj.csv: ")
    assert "\n" not in message and len(message) < 300
    assert sleeps == []
