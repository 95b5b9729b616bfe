"""The installed ``laneintent`` command: predictions from trained models."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import typer

from laneintent import __version__
from laneintent.errors import LaneintentError

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="Lane-change intention prediction on highways (LCL / LK / LCR).")


def _fail(exc: LaneintentError) -> None:
    if os.environ.get("LANEINTENT_TRACEBACK"):
        raise exc
    print(f"error: {exc}", file=sys.stderr)
    raise SystemExit(1) from None


@app.callback(invoke_without_command=True)
def main(version: bool = typer.Option(False, "--version", help="Print the version.")) -> None:
    if version:
        typer.echo(__version__)


@app.command()
def predict(
    models: Path = typer.Option(Path("models"), help="Directory with ae/ and mcbe/."),
    windows: Path | None = typer.Option(None, help="Window Parquet file to score."),
    trajectories: Path | None = typer.Option(None, help="Trajectory Parquet (one recording)."),
    vehicle: list[int] = typer.Option([], help="Target vehicle id (with --trajectories)."),
    frame: list[int] = typer.Option([], help="Last history frame, one per --vehicle."),
    geometry: Path | None = typer.Option(
        None, help="geometry.json of the site (default: beside the trajectory file)."),
    out: Path | None = typer.Option(None, help="Write predictions here (.parquet or .csv)."),
    members: int | None = typer.Option(None, help="Use only the first k ensemble members."),
) -> None:
    """Probabilities of LCL, LK and LCR within the horizon.

    Either score every window of a window file (``--windows``), or build the windows of given
    vehicles at given frames from a trajectory table (``--trajectories --vehicle --frame``),
    with the same code as the preprocess stage.
    """
    from laneintent.predictor import Predictor

    try:
        if (windows is None) == (trajectories is None):
            raise LaneintentError("give exactly one of --windows or --trajectories")
        predictor = Predictor.load(models, n_members=members)
        if windows is not None:
            table = predictor.predict_file(windows)
        else:
            table = _predict_vehicles(predictor, trajectories, geometry, vehicle, frame)
        if out is None:
            for row in table.to_pylist():
                typer.echo(json.dumps(row))
            return
        from laneintent.artifacts import atomic_path, write_parquet

        if out.suffix == ".csv":
            import pyarrow.csv as pacsv

            with atomic_path(out) as tmp:
                pacsv.write_csv(table, tmp)
        else:
            write_parquet(table, out)
        typer.echo(f"{table.num_rows} predictions → {out}", err=True)
    except LaneintentError as exc:
        _fail(exc)


def _predict_vehicles(predictor, trajectories: Path, geometry: Path | None,
                      vehicle: list[int], frame: list[int]):
    import pyarrow as pa

    from laneintent.labels import CLASS_NAMES
    from laneintent.sites import SiteGeometry
    from laneintent.windows import read_trajectories

    if not vehicle or len(vehicle) != len(frame):
        raise LaneintentError("give one --frame for each --vehicle (at least one)")
    site_geometry = SiteGeometry.from_json(geometry or trajectories.parent / "geometry.json")
    table = read_trajectories(trajectories, site_geometry)
    proba = predictor.predict_vehicle(predictor.index(table, site_geometry), vehicle, frame)
    columns = {"vehicle_id": vehicle, "frame": frame}
    columns.update({f"p_{name}": proba[:, code].tolist()
                    for code, name in enumerate(CLASS_NAMES)})
    return pa.table(columns)
