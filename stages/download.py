"""``download`` stage: canonical trajectory tables per site and recording.

Writes ``<out>/<site>/<recording>.parquet`` and ``<out>/<site>/geometry.json`` for every site,
and ``metrics/download.json``. Wall-clock timings (simulation and stage times) go to
``<out>/timings.json`` instead, so that ``dvc metrics diff`` shows data, not clock noise. The
whole output directory is built beside the target and swapped in at the end, so a failed run
leaves the previous output untouched.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from pathlib import Path

import typer

from laneintent.artifacts import atomic_directory, split_timings, write_json, write_parquet
from laneintent.config import DownloadConfig
from laneintent.data.sites import SiteGeometry, ngsim_geometry, sim_geometry
from laneintent.data.sources import Recording
from laneintent.data.stats import site_totals, trajectory_figures
from laneintent.errors import ConfigError
from stages._common import PARAMS_OPTION_HELP, run_stage, stage_configs

app = typer.Typer(add_completion=False, help=__doc__)


def recordings_for(site: str, config: DownloadConfig, seed: int,
                   workdir: Path) -> tuple[SiteGeometry, Iterator[Recording]]:
    """The geometry of ``site`` and its recordings from ``download.source``."""
    if config.source == "sim":
        from laneintent.data.sources import sim

        return sim_geometry(site), sim.simulate_site(site, config.sim, seed=seed,
                                                      workdir=workdir)
    from laneintent.data.sources import ngsim

    if config.source == "ngsim":
        return ngsim_geometry(site), ngsim.download_portal(site, config.portal)
    if not config.path:
        raise ConfigError("params: download.path: required when download.source is 'local'")
    return ngsim_geometry(site), ngsim.read_local(Path(config.path), site)


@app.command()
def main(
    out: Path = typer.Option(Path("data/raw"), help="Output directory of trajectory tables."),
    metrics: Path = typer.Option(Path("metrics/download.json"), help="Metrics JSON to write."),
    params: Path = typer.Option(Path("params.yaml"), help=PARAMS_OPTION_HELP),
) -> None:
    """Simulate or fetch both NGSIM sites into canonical Parquet trajectory tables."""

    def run() -> None:
        base, config = stage_configs(params, "base", "download")
        report: dict[str, object] = {"source": config.source, "sites": {}}
        timings: dict[str, dict[str, object]] = {}
        with atomic_directory(out) as staging:
            for site in base.sites:
                started = time.perf_counter()
                geometry, recordings = recordings_for(site, config, base.seed,
                                                      staging / f".work-{site}")
                site_dir = staging / site
                site_dir.mkdir(parents=True)
                geometry.to_json(site_dir / "geometry.json")
                per_recording: dict[str, dict[str, float]] = {}
                site_timings: dict[str, object] = {"recordings": {}}
                for rec in recordings:
                    write_parquet(rec.table, site_dir / f"{rec.recording}.parquet")
                    figures = trajectory_figures(rec.table, geometry)
                    source_figures, clock = split_timings(dict(rec.figures))
                    site_timings["recordings"][rec.recording] = clock  # type: ignore[index]
                    per_recording[rec.recording] = {**figures, **dict(rec.repairs),
                                                    **source_figures}
                    typer.echo(f"{site}/{rec.recording}: {figures['rows']} rows, "
                               f"{figures['vehicles']} vehicles, "
                               f"{figures['lane_changes_left']} LCL / "
                               f"{figures['lane_changes_right']} LCR", err=True)
                shutil.rmtree(staging / f".work-{site}", ignore_errors=True)
                report["sites"][site] = {  # type: ignore[index]
                    "recordings": per_recording,
                    "total": site_totals(per_recording),
                }
                site_timings["wall_s"] = round(time.perf_counter() - started, 2)
                timings[site] = site_timings
            write_json(timings, staging / "timings.json")
        write_json(report, metrics)

    run_stage(run)


if __name__ == "__main__":
    app()
