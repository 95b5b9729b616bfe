"""The preprocess stage's site summary of per-recording reports, and the allocator tuning."""

from __future__ import annotations

import ctypes

import pytest

from laneintent.data.windows import extract
from laneintent.data.windows.extract import keep_freed_memory, summarise_site


def _report(lcl: int, lk: int, lcr: int, **counts: object) -> dict[str, object]:
    report: dict[str, object] = {
        "windows": {"LCL": lcl, "LK": lk, "LCR": lcr}, "events_left": 0, "events_right": 0,
        "events_used": 0, "events_skipped": {"too_short": 0, "interim_lane": 0},
        "lc_windows_dropped": 0, "lk_candidates": 0, "test_windows": 0, "vehicles_train": 0,
        "vehicles_test": 0}
    report.update(counts)
    return report


def test_sums_the_recordings_and_shares_the_windows() -> None:
    reports = {
        "0750am-0805am": _report(3, 10, 1, events_left=2, events_right=1, events_used=3,
                                 events_skipped={"too_short": 1, "interim_lane": 0},
                                 lc_windows_dropped=4, lk_candidates=50, test_windows=5,
                                 vehicles_train=8, vehicles_test=2),
        "0805am-0820am": _report(1, 15, 2, events_left=1, events_right=2, events_used=2,
                                 events_skipped={"too_short": 0, "interim_lane": 2},
                                 lc_windows_dropped=1, lk_candidates=70, test_windows=6,
                                 vehicles_train=9, vehicles_test=3),
    }
    summary = summarise_site(reports)
    assert summary["windows"] == {"LCL": 4, "LK": 25, "LCR": 3}
    assert summary["windows_total"] == 32
    assert summary["shares"] == {"LCL": 0.125, "LK": 0.7812, "LCR": 0.0938}  # 4 decimals
    assert summary["events_found"] == {"left": 3, "right": 3}
    assert summary["events_used"] == 5
    assert summary["events_skipped"] == {"too_short": 1, "interim_lane": 2}
    assert summary["lc_windows_dropped"] == 5 and summary["lk_candidates"] == 120
    assert summary["test_windows"] == 11
    assert summary["vehicles"] == {"train": 17, "test": 5}
    assert summary["recordings"] is reports
    assert list(summary) == ["windows", "windows_total", "shares", "events_found",
                             "events_used", "events_skipped", "lc_windows_dropped",
                             "lk_candidates", "test_windows", "vehicles", "recordings"]


def test_a_site_without_windows_has_zero_shares() -> None:
    summary = summarise_site({"rec": _report(0, 0, 0)})
    assert summary["windows_total"] == 0
    assert summary["shares"] == {"LCL": 0.0, "LK": 0.0, "LCR": 0.0}


class FakeLibc:
    def __init__(self) -> None:
        self.calls: list[tuple[int, int]] = []

    def mallopt(self, param: int, value: int) -> int:
        self.calls.append((param, value))
        return 1


def test_keep_freed_memory_sets_the_three_glibc_thresholds(
        monkeypatch: pytest.MonkeyPatch) -> None:
    libc = FakeLibc()
    names: list[str] = []

    def fake_cdll(name: str) -> FakeLibc:
        names.append(name)
        return libc

    monkeypatch.setattr(extract.ctypes, "CDLL", fake_cdll)
    keep_freed_memory()
    assert names == ["libc.so.6"]
    # M_ARENA_MAX = -8, M_MMAP_THRESHOLD = -3, M_TRIM_THRESHOLD = -1 (glibc's malloc.h).
    assert libc.calls == [(-8, 1), (-3, 1 << 30), (-1, 1 << 62)]


def test_keep_freed_memory_is_a_no_op_without_glibc(monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> None:
        raise OSError(f"{name}: cannot open shared object file")

    monkeypatch.setattr(ctypes, "CDLL", missing)
    assert keep_freed_memory() is None
