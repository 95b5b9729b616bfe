"""The installed ``laneintent`` command: predictions from trained models."""

from __future__ import annotations

import inspect
import json
import os
import re
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import typer

from laneintent import __version__
from laneintent.errors import LaneintentError

if TYPE_CHECKING:
    from laneintent.config import SmoothingConfig
    from laneintent.experiments.claims import Run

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
    input_smoothing: str = typer.Option(
        "trained", help="Smoothing of --trajectories: trained (as the model was trained), "
        "none, or savgol (e.g. raw NGSIM files with a model trained on the simulation)."),
    smoothing_window: int = typer.Option(11, help="savgol: frames (odd)."),
    smoothing_order: int = typer.Option(2, help="savgol: polynomial order."),
    prior: str = typer.Option(
        "balanced", help="Class prior of the probabilities: balanced (as trained, the "
        "paper's balanced test sets), data (the training windows' class shares) or shares "
        "LCL,LK,LCR such as 0.03,0.94,0.03 (Bayes' rule re-weighting)."),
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
        _check_prior(prior)
        smoothing = _input_smoothing(input_smoothing, smoothing_window, smoothing_order,
                                     windows is not None)
        predictor = Predictor.load(models, n_members=members, input_smoothing=smoothing,
                                   prior=prior)
        if windows is not None:
            table = predictor.predict_file(windows, progress=True)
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


def _check_prior(prior: str) -> None:
    """A bad ``--prior`` fails in one line before any model is loaded."""
    import numpy as np

    from laneintent.data.labels import CLASS_NAMES
    from laneintent.models.prior import parse_prior

    parse_prior(prior, data_prior=np.full(len(CLASS_NAMES), 1.0 / len(CLASS_NAMES)),
                option="--prior")


def _input_smoothing(method: str, window: int, order: int,
                     window_file: bool) -> SmoothingConfig | None:
    """The ``--input-smoothing`` options as a SmoothingConfig; ``None`` = as trained."""
    from laneintent.config import SmoothingConfig
    from laneintent.errors import FieldError

    if method == "trained":
        return None
    if method not in ("none", "savgol"):
        raise LaneintentError(f"--input-smoothing {method!r}: expected trained, none or savgol")
    if window_file:
        raise LaneintentError("--input-smoothing applies to --trajectories only (a window "
                              "file's features are already built)")
    try:
        return SmoothingConfig(method=method, window=window, order=order)  # type: ignore[arg-type]
    except FieldError as exc:
        raise LaneintentError(f"--smoothing-{exc.name} {exc.value}: {exc.reason}") from None


def _predict_vehicles(predictor, trajectories: Path, geometry: Path | None,
                      vehicle: list[int], frame: list[int]):
    import pyarrow as pa

    from laneintent.data.labels import CLASS_NAMES
    from laneintent.data.sites import SiteGeometry, geometry_for_recording
    from laneintent.data.windows.io import read_trajectories

    if not vehicle or len(vehicle) != len(frame):
        raise LaneintentError("give one --frame for each --vehicle (at least one)")
    # A highD carriageway has its own geometry beside it; NGSIM sites share geometry.json.
    site_geometry = (SiteGeometry.from_json(geometry) if geometry
                     else geometry_for_recording(trajectories))
    table = read_trajectories(trajectories, site_geometry)
    proba = predictor.predict_vehicle(predictor.index(table, site_geometry), vehicle, frame)
    columns = {"vehicle_id": vehicle, "frame": frame}
    columns.update({f"p_{name}": proba[:, code].tolist()
                    for code, name in enumerate(CLASS_NAMES)})
    return pa.table(columns)


@app.command()
def claims(
    exp_json: Path | None = typer.Option(
        None, "--exp-json", help="Saved `dvc exp show --json` output (default: run it here)."),
    metrics_dir: Path | None = typer.Option(
        None, "--metrics-dir", help="One subdirectory per run, each with evaluate.json, "
        "imbalance.json, generalize.json, params.yaml and optionally transfer.json."),
    out_json: Path = typer.Option(Path("studies/results/claims.json"), "--out-json",
                                  help="Where to write the claims as JSON."),
    out_md: Path = typer.Option(Path("studies/results/claims.md"), "--out-md",
                                help="Where to write the claims table (Markdown)."),
    where: list[str] = typer.Option(
        [], "--where", help="Keep only runs whose params.yaml has KEY=VALUE (dotted key, "
        "repeatable), e.g. --where mcbe.encoder_placement=per_learner."),
    commits: int | None = typer.Option(
        None, "--commits", min=1, help="Read the experiments of the last N commits (`dvc exp "
        "show -n N`; default: those of HEAD only), e.g. a grid queued before a commit."),
) -> None:
    """The paper's claims across seeds: per-seed values, mean, 95 % t interval and verdict.

    Reads every finished DVC experiment (run a grid with `dvc exp run --queue -S
    'base.seed=0,1,2,3,4'` and `dvc queue start`), or the run directories of
    --metrics-dir; keeps the newest complete run of each seed. When every kept run has
    metrics/transfer.json, the real-road targets are judged across seeds as well, and beside
    the seeds' interval with the real sample's own (vehicles resampled). With a grid over
    more than seeds, --where picks one configuration's runs. DVC lists the experiments of
    HEAD only: after a commit, --commits N reaches back to those of the last N commits.
    """
    from laneintent.artifacts import write_json, write_text
    from laneintent.experiments import claims as paper_claims

    try:
        if exp_json is not None and metrics_dir is not None:
            raise LaneintentError("give at most one of --exp-json or --metrics-dir")
        if commits is not None and (exp_json is not None or metrics_dir is not None):
            raise LaneintentError("--commits reads DVC here: not with --exp-json or "
                                  "--metrics-dir (for a saved file: dvc exp show --json -n N)")
        conditions = paper_claims.parse_where(where)
        if metrics_dir is not None:
            runs, notes = _claims_runs_from_dir(metrics_dir), []
        else:
            document, source = _exp_show_document(exp_json, commits)
            runs, notes = paper_claims.runs_from_exp_show(document, source=source)
        if conditions:
            runs, left_out = paper_claims.filter_runs(runs, conditions)
            notes += left_out
            if not runs:
                raise LaneintentError("no run matches --where " + " ".join(where)
                                      + (f" ({left_out[0]})" if left_out else ""))
        if metrics_dir is None:
            runs = [_full_metrics(run, notes) for run in runs]
        # Explicit run directories must all be complete; a DVC listing holds old commits and
        # unfinished experiments, which are skipped with a note instead.
        selection = paper_claims.select_runs(runs, strict=metrics_dir is not None, notes=notes)
        result = paper_claims.compute_claims(selection, where=conditions)
        write_json(result, out_json)
        write_text(paper_claims.render_markdown(result), out_md)
        typer.echo(f"{result['n_seeds']} seed(s) {selection.seeds} → {out_json}, {out_md}",
                   err=True)
    except LaneintentError as exc:
        _fail(exc)


def _read_json_file(path: Path) -> object:
    from laneintent.errors import DataError

    try:
        text = path.read_text()
    except FileNotFoundError:
        raise DataError("file not found", path=path) from None
    except OSError as exc:
        raise DataError(f"cannot read: {exc.strerror}", path=path) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"not valid JSON: {exc.msg}", path=path, row=exc.lineno) from None


def _claims_runs_from_dir(root: Path) -> list[Run]:
    from datetime import datetime

    import yaml

    from laneintent.errors import DataError
    from laneintent.experiments import claims as paper_claims

    if not root.is_dir():
        raise DataError("not a directory", path=root)
    run_dirs = sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
    if not run_dirs:
        raise DataError("no run subdirectories (one per run, each with evaluate.json, "
                        "imbalance.json, generalize.json, params.yaml)", path=root)
    runs = []
    for run_dir in run_dirs:
        params_path = run_dir / "params.yaml"
        try:
            params = yaml.safe_load(params_path.read_text())
        except FileNotFoundError:
            raise DataError("file not found", path=params_path) from None
        except yaml.YAMLError as exc:
            raise DataError(f"not valid YAML: {str(exc).splitlines()[0]}",
                            path=params_path) from None
        paths = {name: run_dir / f"{name}.json" for name in paper_claims.CLAIM_FILES}
        # An optional file is read only where it exists; one that is there but broken is an
        # error like any other.
        paths.update({name: run_dir / f"{name}.json" for name in paper_claims.OPTIONAL_FILES
                      if (run_dir / f"{name}.json").exists()})
        metrics = {name: _read_json_file(path) for name, path in paths.items()}
        # The evaluate file's time stands in for the run's time when two share a seed.
        stamp = datetime.fromtimestamp(paths["evaluate"].stat().st_mtime)
        # The run is named relative to --metrics-dir: the claims files are committed, and a
        # machine's temporary path says nothing to their reader.
        runs.append(paper_claims.run_from_files(
            run_dir.relative_to(root).as_posix(), params, metrics,
            {n: str(p) for n, p in paths.items()},
            params_path=str(params_path), timestamp=stamp))
    return runs


def _exp_show_document(exp_json: Path | None, commits: int | None = None
                       ) -> tuple[object, str]:
    import shutil
    import subprocess

    from laneintent.errors import DataError

    if exp_json is not None:
        return _read_json_file(exp_json), str(exp_json)
    dvc = shutil.which("dvc")
    command = [dvc] if dvc else [sys.executable, "-m", "dvc"]
    arguments = ["exp", "show", "--json", *(["-n", str(commits)] if commits else [])]
    shown = " ".join(["dvc", *arguments])
    try:
        proc = subprocess.run([*command, *arguments], capture_output=True, text=True,
                              check=False)
    except OSError as exc:
        raise LaneintentError(f"cannot run {shown}: {exc}") from None
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.splitlines() if line.strip()]
        raise LaneintentError(f"{shown} failed (exit {proc.returncode})"
                              + (f": {lines[-1].strip()}" if lines else ""))
    source = f"{shown} output"
    try:
        return json.loads(proc.stdout), source
    except json.JSONDecodeError as exc:
        raise DataError(f"not valid JSON: {exc.msg}", path=source, row=exc.lineno) from None


def _read_rev_json(rev: str, path: str) -> tuple[object, str | None]:
    """``(parsed file, None)`` or ``(None, why not)`` for ``path`` at Git ``rev``."""
    import subprocess

    if rev == "workspace":
        try:
            return json.loads(Path(path).read_text()), None
        except OSError as exc:
            return None, exc.strerror or str(exc)
        except json.JSONDecodeError as exc:
            return None, f"not valid JSON: {exc.msg}"
    try:
        # "./" makes Git resolve the path from here, like DVC's paths (from the DVC root).
        proc = subprocess.run(["git", "show", f"{rev}:./{path}"], capture_output=True,
                              text=True, check=False)
    except OSError as exc:
        return None, f"cannot run git: {exc}"
    if proc.returncode != 0:
        return None, (proc.stderr.strip().splitlines() or ["git show failed"])[-1]
    try:
        return json.loads(proc.stdout), None
    except json.JSONDecodeError as exc:
        return None, f"not valid JSON: {exc.msg}"


def _full_metrics(run: Run, notes: list[str]) -> Run:
    """``run`` with its metric files read in full: DVC's listing drops list-valued metrics."""
    from datetime import datetime

    full: dict[str, object] = {}
    for name, path in run.paths.items():
        data, problem = _read_rev_json(str(run.rev), path)
        if problem is None:
            full[name] = data
        else:
            notes.append(f"{path} of {run.label}: full file not readable ({problem}); "
                         "dvc exp show alone lacks its lists (by_members, detection curves)")
    stamp = None
    if run.rev == "workspace" and "evaluate" in full:
        # The workspace has no commit time: its file's time ranks it among the experiments of
        # the same seed.
        stamp = datetime.fromtimestamp(Path(run.paths["evaluate"]).stat().st_mtime)
    return run.with_metrics(full, timestamp=stamp)


@app.command()
def live(
    models: Path = typer.Option(Path("models"), help="Directory with ae/ and mcbe/."),
    site: str = typer.Option("us101", help="Simulated site: us101 or i80."),
    recording: str = typer.Option("heavy", help="Simulated recording: mild, moderate, heavy."),
    duration: float = typer.Option(120.0, help="Simulated seconds after the warm-up."),
    seed: int = typer.Option(0, help="base.seed of the simulation (as download uses it)."),
    out: Path = typer.Option(Path("live"), help="Output directory."),
    threshold: float | None = typer.Option(
        None, help="Announce a side at this probability ... [default: 0.5, or --operating's]"),
    steps: int | None = typer.Option(
        None, help="... reached on this many consecutive 0.1 s steps. [default: 3, or "
        "--operating's]"),
    operating: Path | None = typer.Option(
        None, help="Take the point from the operating stage's details "
        "(metrics/details/operating.json); --threshold / --steps still win."),
    threads: int = typer.Option(1, help="torch / BLAS threads of the loop."),
    replay: Path | None = typer.Option(
        None, help="Replay a recorded trajectory Parquet (one recording) instead of SUMO."),
    geometry: Path | None = typer.Option(
        None, help="With --replay: geometry.json (default: beside the trajectory file)."),
    animate: bool = typer.Option(False, help="Also write an animation (GIF) and a still."),
    animate_start: float = typer.Option(0.0, help="Animation start (s after the warm-up)."),
    animate_seconds: float = typer.Option(20.0, help="Animation length (s)."),
    bootstrap: int = typer.Option(1000, help="Bootstrap resamples of the intervals."),
    input_smoothing: str = typer.Option(
        "trained", help="Smoothing of the scored trajectories: trained (as the model was "
        "trained), none, or savgol (e.g. replaying raw NGSIM with a model trained on the "
        "simulation)."),
    smoothing_window: int = typer.Option(11, help="savgol: frames (odd)."),
    smoothing_order: int = typer.Option(2, help="savgol: polynomial order."),
    prior: str = typer.Option(
        "balanced", help="Class prior the announcer decides on: balanced (as trained, the "
        "paper's balanced test sets), data (the training windows' class shares) or shares "
        "LCL,LK,LCR such as 0.03,0.94,0.03 (Bayes' rule re-weighting)."),
) -> None:
    """Run the predictor inside a SUMO scene of the simulated default, step by step.

    Every 0.1 s every vehicle in the section with 4 s of history is scored (windows built by
    the preprocess code from a per-vehicle ring buffer, one batch per step); a side is
    announced when its probability stays >= --threshold for --steps steps, and matched to the
    vehicle's lane-border crossings. Writes <out>/live.json (the live stage's metrics),
    lead_time.csv/.png, trajectories.parquet (the recorded scene), scored.parquet (every
    prediction), and with --animate live.gif and frame.png.
    """
    try:
        smoothing = _input_smoothing(input_smoothing, smoothing_window, smoothing_order,
                                     window_file=False)
        _check_prior(prior)
        chosen = None
        if operating is not None:
            from laneintent.evaluation.operating import chosen_point

            chosen = chosen_point(operating)
        threshold = threshold if threshold is not None else (chosen[0] if chosen else 0.5)
        steps = steps if steps is not None else (chosen[1] if chosen else 3)
        _live(models, site, recording, duration, seed, out, threshold, steps, threads, replay,
              geometry, animate, animate_start, animate_seconds, bootstrap, smoothing, prior)
    except LaneintentError as exc:
        _fail(exc)


def _live(models: Path, site: str, recording: str, duration: float, seed: int, out: Path,
          threshold: float, steps: int, threads: int, replay: Path | None,
          geometry: Path | None, animate: bool, animate_start: float, animate_seconds: float,
          bootstrap: int, input_smoothing: SmoothingConfig | None,
          prior: str = "balanced") -> None:
    import tempfile

    import pyarrow as pa

    from laneintent.artifacts import write_json, write_parquet
    from laneintent.config import DownloadConfig, LiveConfig, parse_section
    from laneintent.data.labels import CLASS_NAMES
    from laneintent.data.sites import SiteGeometry, sim_geometry
    from laneintent.live.loop import live_metrics, run_replay, run_scene
    from laneintent.live.plots import write_histogram_csv, write_histogram_png
    from laneintent.predictor import Predictor

    config = parse_section(LiveConfig, {
        "site": site, "recording": recording, "duration_s": duration, "threshold": threshold,
        "consecutive_steps": steps, "threads": threads, "bootstrap_resamples": bootstrap},
        "live")
    predictor = Predictor.load(models, input_smoothing=input_smoothing, prior=prior)
    if replay is not None:
        from laneintent.data.windows.io import read_trajectories

        site_geometry = SiteGeometry.from_json(geometry or replay.parent / "geometry.json")
        run = run_replay(predictor, read_trajectories(replay, site_geometry), site_geometry,
                         config, progress=True)
    else:
        site_geometry = sim_geometry(config.site)
        with tempfile.TemporaryDirectory(prefix="laneintent-live-") as workdir:
            run = run_scene(predictor, DownloadConfig().sim, config, seed=seed,
                            workdir=Path(workdir), progress=True)
    result, histogram = live_metrics(run, site_geometry, predictor, config, seed)
    if predictor.deployment_prior is not None:  # balanced: live.json as the live stage's
        result["prior"] = {"spec": prior, "shares": [
            round(float(v), 6) for v in predictor.deployment_prior]}
    out.mkdir(parents=True, exist_ok=True)
    write_json(result, out / "live.json")
    write_histogram_csv(histogram, out / "lead_time.csv")
    write_histogram_png(histogram, result, out / "lead_time.png")
    write_parquet(run.trajectory(), out / "trajectories.parquet")
    scored = run.scored()
    columns = {"vehicle_id": scored["vehicle"], "frame": scored["frame"],
               **{f"p_{name}": scored["proba"][:, code]
                  for code, name in enumerate(CLASS_NAMES)},
               "state": [CLASS_NAMES[s] for s in scored["state"]],
               "announced": scored["announced"]}
    write_parquet(pa.table(columns), out / "scored.parquet")
    if animate:
        from laneintent.live.animation import write_animation

        write_animation(run, site_geometry, predictor.preprocess, config,
                        out / "live.gif", out / "frame.png", start_s=animate_start,
                        seconds=animate_seconds)
    events, latency = result["events"], result["latency"]
    typer.echo(f"live: {result['steps']} steps, vehicles/step mean "
               f"{result['vehicles_per_step']['mean']} max {result['vehicles_per_step']['max']}"
               f"; loop p50/p99 {latency['loop']['p50_ms']}/{latency['loop']['p99_ms']} ms, "
               f"predict {latency['predict']['p50_ms']}/{latency['predict']['p99_ms']} ms; "
               f"{events['lane_changes_announced']}/{events['lane_changes_scored']} changes "
               f"announced, median lead {events['median_lead_s']} s → {out}", err=True)


def plain_help(doc: str | None) -> str:
    """A docstring as terminal help: reST roles and literals as plain text, each paragraph one
    line (the help formatter wraps it to the terminal; hard-wrapped lines would be wrapped
    again)."""
    text = re.sub(r":[a-z]+:`~?([^`]+)`", r"\1", inspect.cleandoc(doc or ""))
    text = text.replace("``", "")
    return "\n\n".join(" ".join(line.strip() for line in paragraph.splitlines())
                       for paragraph in text.split("\n\n"))


for _command in app.registered_commands:
    _command.help = plain_help(_command.help or _command.callback.__doc__)


if __name__ == "__main__":
    app()
