"""Where the real-road figures' spread across seeds comes from -> studies/results/seed_spread.json.

A study run by hand, not a speed target. ``base.seed`` drives two kinds of chance: the
simulated recordings (``download``: demand, departures, driver parameters, tracking noise) and
everything learnt from them (``preprocess``'s vehicle split and LK subsample, the autoencoder's
initialisation and batches, the MCBE's bags, the balanced test subsets). ``dvc exp run -S
base.seed=N`` changes both at once. This study separates them: the recordings of each *data
seed* are simulated once (``download`` with ``base.seed`` = d), and ``preprocess`` ->
``train_ae`` -> ``train_mcbe`` -> ``evaluate`` -> ``transfer`` run on them with ``base.seed`` =
m for each *model seed*. Every stage is the pipeline's own command (``python -m stages.<name>``)
with a copy of ``params.yaml`` that differs only in ``base.seed`` and the ``--set`` overrides.

Per cell: the ``transfer`` headline figures on the real US-101 sample and the simulated test
accuracy; per data seed: the simulated lane changes per site and side. The summary gives, per
figure, the mean over data seeds of the model-seed means and the range of each (how far apart
the data seeds' means lie, and the model seeds' means).

About 4 min per data seed and 3 min per cell on 2 cores (3 x 3: ~40 min)::

    python studies/seed_spread.py
    python studies/seed_spread.py --paired --set download.sim.duration_s=900 \\
        --out studies/results/seed_spread_900s.json
    python studies/seed_spread.py --workdir /tmp/spread   # keep (and reuse) the recordings

The claims of a configuration across seeds without DVC experiments (each seed's ``baselines``
and ``generalize`` as well, ~6 min more per seed; reuses the cells a previous run left)::

    python studies/seed_spread.py --paired --data-seeds 0 ... --data-seeds 9 \\
        --workdir /tmp/spread --reuse --claims-dir /tmp/claims-runs
    laneintent claims --metrics-dir /tmp/claims-runs

A second configuration whose overrides ``baselines`` does not read (e.g.
``mcbe.encoder_placement``) can take each seed's ``baselines`` outputs from the first one's
claims directory instead of rerunning the stage (~2.5 min per seed); the params ``baselines``
lists in ``dvc.yaml`` must be equal in both, or the script stops::

    python studies/seed_spread.py --paired ... --set mcbe.encoder_placement=per_learner \\
        --workdir /tmp/spread --claims-dir /tmp/claims-per-learner --baselines-from /tmp/claims-runs
"""

from __future__ import annotations

import hashlib
import json
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import typer
import yaml

from laneintent.artifacts import write_json
from laneintent.experiments.claims.runs import ClaimInputError, parse_where, with_params_set

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ("balanced_accuracy", "adopted_f1", "lcl_recall", "lcr_recall",
           "lk_false_alarm_rate", "flagged_ttlc_ge_1s", "median_lead_s")
app = typer.Typer(add_completion=False, help=__doc__)


def with_overrides(params: dict, seed: int, overrides: list[str]) -> dict:
    """``params`` with ``base.seed = seed`` and each ``KEY=VALUE`` (dotted key, YAML value)."""
    try:
        return with_params_set(params, {"base.seed": seed,
                                        **parse_where(overrides, option="--set")})
    except ClaimInputError as exc:
        raise typer.BadParameter(str(exc)) from None


def labelled_overrides(text: str, option: str) -> tuple[str, list[str]]:
    """``"LABEL:KEY=VALUE,KEY=VALUE"`` (the ``--case`` / ``--variant`` of the benchmarks that
    compare settings) -> ``(LABEL, ["KEY=VALUE", ...])``; nothing after the colon = the params
    as they are, and a value may hold commas inside brackets (``[9.0, 8.0, 9.0]``)."""
    label, sep, rest = text.partition(":")
    if not sep or not label.strip():
        raise typer.BadParameter(f"{option} {text!r}: expected LABEL:KEY=VALUE,... "
                                 "(nothing after the colon = the params as they are)")
    items, depth, current = [], 0, ""
    for char in rest:
        depth += (char == "[") - (char == "]")
        if char == "," and depth == 0:
            items.append(current)
            current = ""
        else:
            current += char
    items.append(current)
    return label.strip(), [item.strip() for item in items if item.strip()]


DETAILS_OPTIONS = {"metrics": "details", "baselines-out": "baselines-details",
                   "imbalance-out": "imbalance-details", "fidelity": "fidelity-details"}
"""A stage's headline option and the option of its details (:mod:`laneintent.headline`)."""


def with_details(name: str, options: dict[str, Path]) -> dict[str, Path]:
    """``options`` with each headline path given moved to its details option (the file this
    script reads: everything), the headline written beside it as ``headline_<name>``."""
    out = dict(options)
    for headline, details in DETAILS_OPTIONS.items():
        if headline in out and details not in out and name != "train_ae":
            out[details] = out[headline]
            out[headline] = out[details].with_name(f"headline_{out[details].name}")
    return out


def run_stage(name: str, options: dict[str, Path], params: Path, log: Path) -> None:
    """``python -m stages.<name>`` from the project root, its output appended to ``log``;
    the files named by ``options`` hold the stage's details (:func:`with_details`)."""
    options = with_details(name, options)
    command = [sys.executable, "-m", f"stages.{name}"]
    for option, value in options.items():
        command += [f"--{option}", str(value)]
    command += ["--params", str(params)]
    with log.open("a") as stream:
        done = subprocess.run(command, cwd=ROOT, stdout=stream, stderr=subprocess.STDOUT)
    if done.returncode != 0:
        tail = log.read_text().strip().splitlines()[-1:]
        raise SystemExit(f"stages.{name} failed (exit {done.returncode}, log {log}): "
                         f"{tail[0] if tail else ''}")


def simulate(workdir: Path, params: dict, seed: int) -> Path:
    """The recordings of data seed ``seed``: ``<dir>/raw`` and ``<dir>/download.json``, reused
    when the same download params were simulated before in ``workdir``."""
    section = json.dumps({"seed": seed, "sites": params["base"]["sites"],
                          "download": params["download"]}, sort_keys=True)
    directory = workdir / f"data-{seed}-{hashlib.sha256(section.encode()).hexdigest()[:10]}"
    if (directory / "download.json").is_file():
        return directory
    directory.mkdir(parents=True, exist_ok=True)
    params_file = directory / "params.yaml"
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    run_stage("download", {"out": directory / "raw", "metrics": directory / "download.json"},
              params_file, directory / "log.txt")
    return directory


def windows_for(data: Path, params: dict, seed: int) -> Path:
    """``preprocess``'s windows of ``data``'s recordings for ``params``, built once: reused
    when a previous run (or ``seed_spread.py``'s cell of the same seed) left them with the same
    ``base`` and ``preprocess`` params."""
    cell = data / f"model-{seed}"
    windows = cell / "windows"
    previous = cell / "params.yaml"
    if windows.is_dir() and previous.is_file():
        old = yaml.safe_load(previous.read_text())
        if all(old.get(key) == params.get(key) for key in ("base", "preprocess")):
            return windows
    cell.mkdir(parents=True, exist_ok=True)
    previous.write_text(yaml.safe_dump(params, sort_keys=False))
    (cell / "metrics").mkdir(exist_ok=True)
    run_stage("preprocess", {"raw": data / "raw", "out": windows,
                             "metrics": cell / "metrics" / "preprocess.json"},
              previous, cell / "log.txt")
    return windows


def _same_params(cell: Path, params: dict) -> bool:
    previous = cell / "params.yaml"
    return previous.is_file() and yaml.safe_load(previous.read_text()) == params


def train_and_transfer(data: Path, cell: Path, params: dict, reuse: bool = False) -> dict:
    """preprocess -> train_ae -> train_mcbe -> evaluate -> transfer on ``data``'s recordings;
    the transfer summary. ``reuse``: the cell was left by a run with the same params
    (:func:`_same_params`, checked before anything here rewrites them), so a ``transfer.json``
    in it is read, not rerun."""
    windows, models, metrics = cell / "windows", cell / "models", cell / "metrics"
    if reuse and (metrics / "transfer.json").is_file():
        return json.loads((metrics / "transfer.json").read_text())["summary"]
    cell.mkdir(parents=True, exist_ok=True)
    params_file, log = cell / "params.yaml", cell / "log.txt"
    params_file.write_text(yaml.safe_dump(params, sort_keys=False))
    metrics.mkdir(exist_ok=True)
    run_stage("preprocess", {"raw": data / "raw", "out": windows,
                             "metrics": metrics / "preprocess.json"}, params_file, log)
    run_stage("train_ae", {"windows": windows, "out": models / "ae",
                           "live": metrics / "train_ae"}, params_file, log)
    run_stage("train_mcbe", {"windows": windows, "ae": models / "ae", "out": models / "mcbe",
                             "metrics": metrics / "train_mcbe.json"}, params_file, log)
    run_stage("evaluate", {"windows": windows, "ae": models / "ae", "mcbe": models / "mcbe",
                           "metrics": metrics / "evaluate.json", "plots": metrics / "plots"},
              params_file, log)
    run_stage("transfer", {"windows": windows, "raw": data / "raw",
                           "download": data / "download.json", "ae": models / "ae",
                           "mcbe": models / "mcbe", "evaluate": metrics / "evaluate.json",
                           "metrics": metrics / "transfer.json",
                           "fidelity": metrics / "fidelity.json", "plots": metrics / "plots"},
              params_file, log)
    return json.loads((metrics / "transfer.json").read_text())["summary"]


CLAIMS_FILES = ("evaluate.json", "imbalance.json", "generalize.json", "transfer.json")


def _leaf(params: dict, dotted: str) -> object:
    value: object = params
    for part in dotted.split("."):
        if not isinstance(value, dict) or part not in value:
            return KeyError(dotted)  # a sentinel that compares unequal to any value
        value = value[part]
    return value


def baselines_params_differ(earlier: dict, current: dict) -> list[str]:
    """The params ``baselines`` lists in ``dvc.yaml`` whose values differ between two runs'
    params: their ``baselines`` outputs are interchangeable only when this is empty."""
    listed = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]["baselines"]["params"]
    keys = [key for key in listed if isinstance(key, str)]
    return [key for key in keys if repr(_leaf(earlier, key)) != repr(_leaf(current, key))]


def claims_run(cell: Path, run_dir: Path, reuse: bool = False,
               baselines_from: Path | None = None) -> None:
    """``baselines`` and ``generalize`` on a trained cell's windows, then the cell as one run
    directory of ``laneintent claims --metrics-dir``: its params and the four metric files
    the claims read. ``reuse``: as for :func:`train_and_transfer`, a metric file already there
    is kept. ``baselines_from``: an earlier run directory of the same seed whose
    ``imbalance.json`` is taken instead of running ``baselines`` (refused when a param that
    ``baselines`` reads differs)."""
    params_file, log, metrics = cell / "params.yaml", cell / "log.txt", cell / "metrics"
    if baselines_from is not None:
        earlier = baselines_from / "params.yaml"
        if not (earlier.is_file() and (baselines_from / "imbalance.json").is_file()):
            raise SystemExit(f"--baselines-from: {baselines_from} has no params.yaml and "
                             "imbalance.json of an earlier claims run")
        differ = baselines_params_differ(yaml.safe_load(earlier.read_text()),
                                         yaml.safe_load(params_file.read_text()))
        if differ:
            raise SystemExit(f"--baselines-from: {earlier} differs in params baselines reads: "
                             f"{', '.join(differ)}")
        shutil.copyfile(baselines_from / "imbalance.json", metrics / "imbalance.json")
    elif not (reuse and (metrics / "imbalance.json").is_file()):
        run_stage("baselines", {"windows": cell / "windows",
                                "baselines-out": metrics / "baselines.json",
                                "imbalance-out": metrics / "imbalance.json",
                                "timings-out": metrics / "baselines_timings.json"},
                  params_file, log)
    if not (reuse and (metrics / "generalize.json").is_file()):
        run_stage("generalize", {"windows": cell / "windows",
                                 "metrics": metrics / "generalize.json"}, params_file, log)
    run_dir.mkdir(parents=True, exist_ok=True)
    for name in CLAIMS_FILES:
        shutil.copyfile(metrics / name, run_dir / name)
    shutil.copyfile(params_file, run_dir / "params.yaml")


def lane_changes(download: Path) -> dict[str, dict[str, int]]:
    """Simulated lane changes per site and side (``download.json``)."""
    sites = json.loads(download.read_text())["sites"]
    return {site: {side: sum(recording[f"lane_changes_{side}"]
                             for recording in values["recordings"].values())
                   for side in ("left", "right")}
            for site, values in sites.items()}


def spread(cells: list[dict], data_seeds: list[int], model_seeds: list[int]) -> dict:
    """Per figure: the grand mean, the data seeds' means (over model seeds) and the model
    seeds' means (over data seeds), with the range of each."""
    summary: dict[str, dict] = {}
    for figure in ("simulated_accuracy", "accuracy_gap", *FIGURES):
        value = {(c["data_seed"], c["model_seed"]): c[figure] for c in cells
                 if c[figure] is not None}
        by_data = {d: float(np.mean([v for (dd, _), v in value.items() if dd == d]))
                   for d in data_seeds}
        by_model = {m: float(np.mean([v for (_, mm), v in value.items() if mm == m]))
                    for m in model_seeds}
        summary[figure] = {
            "mean": round(float(np.mean(list(value.values()))), 4),
            "by_data_seed": {str(d): round(v, 4) for d, v in by_data.items()},
            "by_model_seed": {str(m): round(v, 4) for m, v in by_model.items()},
            "data_seed_range": round(max(by_data.values()) - min(by_data.values()), 4),
            "model_seed_range": round(max(by_model.values()) - min(by_model.values()), 4),
        }
    return summary


@app.command()
def main(
    params: Path = typer.Option(ROOT / "params.yaml", help="params.yaml to start from."),
    data_seeds: list[int] = typer.Option([0, 1, 2], help="base.seed of the simulation."),
    model_seeds: list[int] = typer.Option([0, 1, 2], help="base.seed of everything after it."),
    paired: bool = typer.Option(False, help="Only model seed = data seed (what `dvc exp run "
                                "-S base.seed=N` gives), not the whole grid."),
    set_: list[str] = typer.Option([], "--set", help="KEY=VALUE override, e.g. "
                                   "download.sim.duration_s=900."),
    workdir: Path | None = typer.Option(None, help="Keep recordings and models here (reused "
                                        "by a later run); default: a temporary directory."),
    reuse: bool = typer.Option(False, help="With --workdir: a cell trained before with the "
                               "same params is read, not rerun (code changes since are not "
                               "seen)."),
    claims_dir: Path | None = typer.Option(
        None, help="With --paired: also run baselines and generalize per seed and write one "
        "run directory per seed here, for `laneintent claims --metrics-dir`."),
    baselines_from: Path | None = typer.Option(
        None, help="With --claims-dir: take each seed's baselines outputs from this earlier "
        "claims directory (seed-N/) instead of running baselines; its params that baselines "
        "reads must be equal."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "seed_spread.json"),
) -> None:
    """Simulate each data seed, train and transfer with each model seed, and compare."""
    if claims_dir is not None and not paired:
        raise typer.BadParameter("--claims-dir needs --paired: the claims keep one run per "
                                 "seed, and a grid has several per model seed")
    if baselines_from is not None and claims_dir is None:
        raise typer.BadParameter("--baselines-from needs --claims-dir")
    base = yaml.safe_load(params.read_text())
    started = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="laneintent-spread-") as scratch:
        root = workdir or Path(scratch)
        root.mkdir(parents=True, exist_ok=True)
        cells, recordings = [], {}
        for data_seed in data_seeds:
            data = simulate(root, with_overrides(base, data_seed, set_), data_seed)
            recordings[str(data_seed)] = lane_changes(data / "download.json")
            for model_seed in [data_seed] if paired else model_seeds:
                cell = data / f"model-{model_seed}"
                cell_params = with_overrides(base, model_seed, set_)
                # Judged once, before train_and_transfer rewrites the cell's params: a cell
                # retrained under new params must not keep another run's baselines outputs.
                reusable = reuse and _same_params(cell, cell_params)
                summary = train_and_transfer(data, cell, cell_params, reusable)
                if claims_dir is not None:
                    claims_run(cell, claims_dir / f"seed-{model_seed}", reusable,
                               baselines_from and baselines_from / f"seed-{model_seed}")
                real = summary["real"]
                cells.append({"data_seed": data_seed, "model_seed": model_seed,
                              "simulated_accuracy": round(summary["simulated_accuracy"], 4),
                              "accuracy_gap": round(summary["accuracy_gap"], 4),
                              **{figure: None if real[figure] is None
                                 else round(real[figure], 4) for figure in FIGURES}})
                typer.echo(f"data seed {data_seed}, model seed {model_seed}: real balanced "
                           f"accuracy {real['balanced_accuracy']:.3f}, LCR recall "
                           f"{real['lcr_recall']:.3f}", err=True)
    write_json({
        "study": "real-sample figures: simulation seed (data) x learning seed (model)",
        "params": str(params.name), "overrides": set_,
        "data_seeds": data_seeds, "model_seeds": data_seeds if paired else model_seeds,
        "paired": paired,
        "lane_changes": recordings, "cells": cells,
        "summary": spread(cells, data_seeds, data_seeds if paired else model_seeds),
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "wall_s": round(time.perf_counter() - started, 1),
    }, out)
    typer.echo(f"{len(cells)} cells → {out}", err=True)


if __name__ == "__main__":
    app()
