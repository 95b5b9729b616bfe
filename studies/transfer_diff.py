"""Where two configurations differ on the real sample, window by window.

Written as a JSON under ``studies/results/``.

A study run by hand. ``seed_spread.py --paired`` says *that* a variant moves a real-road score
(over seeds, paired on the same SUMO runs); this says *where*: both sets of trained cells score
the real reference sample's windows (as ``transfer`` windows it, every window), and the share
each gets right is compared per slice, paired by seed
(:mod:`laneintent.experiments.window_slices`): per class, per TTLC bin, per size of the last
step's lateral jump, per lane-change event and per vehicle's lane-keeping windows.
``windows_changed`` adds up to the class's change in windows right, so the slices that carry a
loss stand out.

The cells are the trained ones a ``seed_spread.py --workdir`` run leaves (a cell's
``params.yaml``, ``models/`` and ``windows/``) or a checkout after ``dvc repro`` (``.``); the
baseline and the variant need the same seeds (``base.seed``), one cell each::

    python studies/transfer_diff.py \\
        --baseline . --baseline /tmp/sweep/ramps59/data-1-*/model-1 ... \\
        --variant /tmp/sweep/glitch/data-0-*/model-0 ... \\
        --out studies/results/transfer_diff_glitch.json

Seconds per cell on 2 cores.
"""

from __future__ import annotations

import platform
import time
from pathlib import Path

import numpy as np
import typer
from cue_ablation import cell_inputs

from laneintent.artifacts import write_json
from laneintent.config import AETrainConfig, MCBEConfig, PreprocessConfig
from laneintent.config.validation import parse_section
from laneintent.data.labels import CLASS_NAMES, LK
from laneintent.data.reference import load_reference_sample, reference_geometry
from laneintent.data.windows.io import WindowSet
from laneintent.evaluation.summary import ensemble_proba
from laneintent.experiments.ae_svm import load_shared_encoder, member_probabilities
from laneintent.experiments.transfer import reference_windows
from laneintent.experiments.window_slices import (
    compare_groups,
    compare_slices,
    last_step_jump,
    window_slices,
)
from laneintent.models.archive import load_ensemble

ROOT = Path(__file__).resolve().parents[1]
app = typer.Typer(add_completion=False, help=__doc__)


def cell_predictions(cell: Path, sample) -> tuple[int, WindowSet, np.ndarray]:
    """``(seed, the sample's windows, (N,) predicted classes)`` of one trained cell."""
    models, _, params = cell_inputs(cell)
    preprocess = parse_section(PreprocessConfig, params["preprocess"], "preprocess")
    ae_config = parse_section(AETrainConfig, params["train_ae"], "train_ae")
    mcbe = parse_section(MCBEConfig, params["mcbe"], "mcbe")
    seed = int(params["base"]["seed"])
    windows = reference_windows(sample.table, reference_geometry(), preprocess, seed)
    encoder = load_shared_encoder(models / "ae", mcbe, ae_config)
    proba = member_probabilities(load_ensemble(models / "mcbe"), windows, mcbe, encoder)
    return seed, windows, ensemble_proba(proba).argmax(axis=1)


def by_seed(cells: list[Path], sample, role: str) -> dict[int, tuple[WindowSet, np.ndarray]]:
    """Each cell's windows and predictions keyed by its seed; one cell per seed."""
    result: dict[int, tuple[WindowSet, np.ndarray]] = {}
    for cell in cells:
        seed, windows, predicted = cell_predictions(cell, sample)
        if seed in result:
            raise typer.BadParameter(f"{cell}: a second {role} cell of seed {seed}")
        result[seed] = (windows, predicted)
        typer.echo(f"{role} seed {seed}: {cell}", err=True)
    return result


def same_windows(reference: WindowSet, other: WindowSet, cell: str) -> None:
    """Per-window pairing needs every cell to window the sample alike (labels, TTLC, vehicles,
    frames); the features may differ (e.g. smoothed)."""
    same = (len(reference) == len(other)
            and all(np.array_equal(getattr(reference, name), getattr(other, name))
                    for name in ("labels", "ttlc", "vehicles", "frames")))
    if not same:
        raise typer.BadParameter(f"{cell}: windows the real sample differently from the first "
                                 "baseline cell (other preprocess settings?); per-window "
                                 "pairing needs the same windows")


def paired_predictions(baseline: list[Path], variant: list[Path], sample
                       ) -> tuple[list[int], WindowSet, np.ndarray, np.ndarray]:
    """Both configurations' cells scored on ``sample``, paired by seed: the seeds, the
    (shared) windows and the predicted classes ``(S, N)`` of the baseline and the variant."""
    baseline_cells = by_seed(baseline, sample, "baseline")
    variant_cells = by_seed(variant, sample, "variant")
    if set(baseline_cells) != set(variant_cells):
        raise typer.BadParameter(f"baseline seeds {sorted(baseline_cells)} and variant seeds "
                                 f"{sorted(variant_cells)} differ: the comparison is paired")
    seeds = sorted(baseline_cells)
    windows = baseline_cells[seeds[0]][0]
    for role, cells in (("baseline", baseline_cells), ("variant", variant_cells)):
        for seed in seeds:
            same_windows(windows, cells[seed][0], f"{role} seed {seed}")
    return (seeds, windows, np.stack([baseline_cells[seed][1] for seed in seeds]),
            np.stack([variant_cells[seed][1] for seed in seeds]))


@app.command()
def main(
    baseline: list[Path] = typer.Option(..., help="A trained cell of the baseline "
                                        "configuration (repeatable, one per seed)."),
    variant: list[Path] = typer.Option(..., help="A trained cell of the variant, of the same "
                                       "seeds (repeatable)."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "transfer_diff.json"),
) -> None:
    """Score both configurations' cells on the real sample; compare them slice by slice."""
    started = time.perf_counter()
    sample = load_reference_sample()
    seeds, windows, before, after = paired_predictions(baseline, variant, sample)
    labels = windows.labels
    jump = last_step_jump(windows.sequences)
    slices = window_slices(labels, windows.ttlc, jump)
    lane_change = labels != LK
    result = {
        "study": "hit rate (share of windows predicted as their class) of two configurations' "
                 "models on the real sample's windows, per slice, variant - baseline paired "
                 "by seed with a 95 % t interval over the seeds",
        "baseline_cells": [str(path) for path in baseline],
        "variant_cells": [str(path) for path in variant],
        "seeds": seeds,
        "n_windows": int(len(windows)),
        "class_counts": windows.class_counts(),
        "jump": "last step's v_y minus the mean v_y of the 4 steps (0.8 s) before (m/s)",
        "slices": compare_slices(labels, before, after, slices),
        "events": compare_groups(windows.event_keys(), labels, before, after, lane_change),
        "lk_vehicles": compare_groups(windows.vehicles, labels, before, after, ~lane_change),
        "machine": {"platform": platform.platform(), "python": platform.python_version()},
        "wall_s": round(time.perf_counter() - started, 1),
    }
    write_json(result, out)
    for name in CLASS_NAMES:
        for key, row in result["slices"].items():
            if key.split(" ")[0] == name and row["n_windows"]:
                typer.echo(f"{key:22s} n={row['n_windows']:3d} {row['baseline']:.3f} -> "
                           f"{row['variant']:.3f} ({row['difference']:+.3f}, windows "
                           f"{row['windows_changed']:+.1f})", err=True)
    typer.echo(f"{len(seeds)} seeds → {out}", err=True)


if __name__ == "__main__":
    app()
