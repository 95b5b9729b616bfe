"""Fixtures of the NGSIM source tests."""

from __future__ import annotations

import pandas as pd
import pytest

from tests.data.sources.test_ngsim import us101_portal_data


@pytest.fixture
def portal_data() -> tuple[list[pd.DataFrame], list[str]]:
    """Three US-101 periods and their portal lines (with duplicates, shuffled)."""
    return us101_portal_data()
