"""``preprocess`` stage: labelled observation windows per site (paper §III-A/§III-B).

Reads ``<raw>/<site>/<recording>.parquet`` and ``<raw>/<site>/geometry.json`` (written by
``download``) for every site in ``base.sites`` and writes ``<out>/<site>.parquet`` (window
tables, :func:`laneintent.data.schema.window_schema`) and ``metrics/preprocess.json``: per site the
LCL/LK/LCR window counts and shares (the paper's Table "Distribution of maneuvers"), the
lane-change events found, used and skipped (and why), and the same per recording. The whole
output directory is built beside the target and swapped in at the end, so a failed run leaves
the previous output untouched and writes no metrics.
"""

from __future__ import annotations

import ctypes
import sys
import time
from pathlib import Path

import typer
from tqdm import tqdm

from laneintent.artifacts import atomic_directory, write_json
from laneintent.config import BaseConfig, PreprocessConfig
from laneintent.data.labels import CLASS_NAMES
from laneintent.data.sites import SiteGeometry
from laneintent.data.windows.extract import preprocess_site
from laneintent.data.windows.labels import SKIP_REASONS
from laneintent.errors import DataError
from stages._common import PARAMS_OPTION_HELP, load_params, run_stage, section

app = typer.Typer(add_completion=False, help=__doc__)


def keep_freed_memory() -> None:
    """Ask glibc to keep freed memory for reuse instead of returning it to the system.

    The window builder allocates and frees large arrays per chunk and per recording; returned
    memory must be faulted in again on the next allocation, which on virtual machines costs as
    much as the computation itself. Peak memory is unchanged (the high-water mark is reused).
    A no-op where the C library is not glibc.
    """
    try:
        libc = ctypes.CDLL("libc.so.6")
    except OSError:
        return
    m_trim_threshold, m_mmap_threshold, m_arena_max = -1, -3, -8
    libc.mallopt(m_arena_max, 1)  # thread arenas cannot hold large blocks: share the main one
    libc.mallopt(m_mmap_threshold, 1 << 30)
    libc.mallopt(m_trim_threshold, 1 << 62)


def recording_files(site_dir: Path) -> list[Path]:
    """The recording files of one site, in name order (chronological for NGSIM periods)."""
    if not site_dir.is_dir():
        raise DataError("no trajectories for this site (run the download stage first)",
                        path=site_dir)
    files = sorted(site_dir.glob("*.parquet"))
    if not files:
        raise DataError("no recording files (*.parquet)", path=site_dir)
    return files


def summarise(reports: dict[str, dict[str, object]]) -> dict[str, object]:
    """Site totals of the per-recording reports, with window shares."""
    windows = {name: sum(int(r["windows"][name]) for r in reports.values())  # type: ignore[index]
               for name in CLASS_NAMES}
    total = sum(windows.values())

    def add(key: str) -> int | dict[str, int]:
        first = next(iter(reports.values()))[key]
        if isinstance(first, dict):
            return {k: sum(int(r[key][k]) for r in reports.values())  # type: ignore[index]
                    for k in first}
        return sum(int(r[key]) for r in reports.values())  # type: ignore[call-overload]

    return {
        "windows": windows,
        "windows_total": total,
        "shares": {k: round(v / total, 4) if total else 0.0 for k, v in windows.items()},
        "events_found": {"left": add("events_left"), "right": add("events_right")},
        "events_used": add("events_used"),
        "events_skipped": add("events_skipped"),
        "lc_windows_dropped": add("lc_windows_dropped"),
        "lk_candidates": add("lk_candidates"),
        "test_windows": add("test_windows"),
        "vehicles": {"train": add("vehicles_train"), "test": add("vehicles_test")},
        "recordings": reports,
    }


@app.command()
def main(
    raw: Path = typer.Option(Path("data/raw"), help="Trajectory tables from the download stage."),
    out: Path = typer.Option(Path("data/windows"), help="Output directory of window tables."),
    metrics: Path = typer.Option(Path("metrics/preprocess.json"), help="Metrics JSON to write."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Turn every recording into labelled 20 x 36 observation windows, one Parquet per site."""

    def run() -> None:
        keep_freed_memory()
        all_params = load_params(params)
        base = section(all_params, BaseConfig, "base")
        config = section(all_params, PreprocessConfig, "preprocess")
        sites = {site: recording_files(raw / site) for site in base.sites}
        geometries = {site: SiteGeometry.from_json(raw / site / "geometry.json")
                      for site in base.sites}
        report: dict[str, object] = {"skip_reasons": list(SKIP_REASONS), "sites": {}}
        with atomic_directory(out) as staging:
            for site, files in sites.items():
                started = time.perf_counter()
                with tqdm(desc=f"preprocess {site}", unit="win", unit_scale=True, total=0,
                          file=sys.stderr, leave=False, mininterval=1.0) as bar:
                    reports = preprocess_site(files, geometries[site], config, base.seed,
                                              staging / f"{site}.parquet", progress=bar)
                site_report = summarise(reports)
                report["sites"][site] = site_report  # type: ignore[index]
                w = site_report["windows"]
                typer.echo(f"{site}: {site_report['windows_total']} windows "
                           f"({w['LCL']} LCL / {w['LK']} LK / {w['LCR']} LCR) "
                           f"in {time.perf_counter() - started:.1f} s", err=True)
        write_json(report, metrics)

    run_stage(run)


if __name__ == "__main__":
    app()
