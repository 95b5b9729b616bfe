"""Operating curve of the stream decision -> studies/results/operating_curve.json (+ .png).

A study run by hand: trained models score streams (every window of every vehicle, lane
keeping included, one per 0.1 s frame: ``lk_stride_frames = lc_stride_frames = 1``,
``lk_keep = 1``), the live announcer is replayed over each stream for every threshold and
number of consecutive steps, and each point is measured as the ``live`` stage measures a run
(:mod:`laneintent.evaluation.operating`): false alarms per vehicle-hour, the shares of lane
changes announced >= 1 s and >= 2 s ahead (among those observed that long), the median lead,
with vehicle-bootstrap intervals. Under each prior: ``balanced`` (the probabilities as trained,
the paper's) and ``data`` (re-weighted to the training windows' class shares,
:mod:`laneintent.models.prior`).

The streams are built by :mod:`laneintent.experiments.operating_point` (the ``operating``
stage's code), here over every simulated test vehicle. Sources:

``real``
    The real NGSIM US-101 reference sample (:mod:`laneintent.data.reference`), every window of
    every excerpt, built with the model's own ``preprocess`` settings.
``simulated``
    The test vehicles of the simulated recordings (``data/raw/<site>/*.parquet``; the test
    vehicles are those of ``data/windows/<site>.parquet``'s test split), every window. Skipped,
    and said so in the result, when those files or the models are missing.

Needs trained models, e.g. after ``dvc repro``::

    python studies/operating_curve.py
    python studies/operating_curve.py --models /tmp/run/models --no-simulated
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import typer
import yaml

from laneintent.artifacts import atomic_path, write_json
from laneintent.config import SECTIONS, parse_section
from laneintent.evaluation.operating import WindowStream, best_point, operating_curve
from laneintent.experiments.operating_point import (
    real_stream,
    simulated_stream,
    test_vehicle_keys,
)
from laneintent.predictor import Predictor

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_THRESHOLDS = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.85, 0.9, 0.95]
DEFAULT_STEPS = [1, 2, 3, 5]
PRIORS = ("balanced", "data")

app = typer.Typer(add_completion=False, help=__doc__)


def shown_path(path: Path) -> str:
    """``path`` relative to the repository when inside it, else its name only: the result is
    committed, and a machine's absolute path says nothing to its reader."""
    resolved = path.resolve()
    return (str(resolved.relative_to(ROOT)) if resolved.is_relative_to(ROOT)
            else f"{path.name} (outside the repository)")


def curves(scored: WindowStream, predictor: Predictor, thresholds: list[float],
           steps: list[int], options: dict, max_fa: float) -> dict[str, object]:
    """The curve and its headline points under each prior."""
    result: dict[str, object] = {
        "windows": len(scored),
        "vehicles": int(len(np.unique(scored.vehicle))),
        "class_counts": np.bincount(np.asarray(scored.label, dtype=np.int64),
                                    minlength=3).tolist()}
    for prior in PRIORS:
        proba = predictor.ensemble.correct(np.asarray(scored.proba), prior)
        stream = dataclasses.replace(scored, proba=proba)
        points = operating_curve(stream, thresholds, steps, **options)
        result[prior] = {
            "points": points,
            "best_1s": _headline(best_point(points, max_false_alarms_per_vehicle_hour=max_fa,
                                            lead_s=1.0)),
            "best_2s": _headline(best_point(points, max_false_alarms_per_vehicle_hour=max_fa,
                                            lead_s=2.0)),
            "at_0.5_3": _headline(next((p for p in points if p["threshold"] == 0.5
                                        and p["consecutive_steps"] == 3), None)),
        }
    return result


def _headline(point: dict | None) -> dict | None:
    if point is None:
        return None
    boot = point["bootstrap"]
    return {key: point[key] for key in ("threshold", "consecutive_steps",
                                        "false_alarms_per_vehicle_hour",
                                        "false_alarms_per_vehicle_hour_upper",
                                        "announcements_unresolved", "announced_lead_ge",
                                        "median_lead_s", "lane_changes_scored",
                                        "observed_lead_ge")} | {
        "intervals": {k: boot.get(k) for k in ("false_alarms_per_vehicle_hour",
                                               "announced_lead_ge_1s", "announced_lead_ge_2s",
                                               "median_lead_s")}}


def write_figure(sources: dict[str, dict], path: Path, max_fa: float) -> None:
    """Share announced >= 1 s (solid) and >= 2 s (dotted) against false alarms per
    vehicle-hour, one panel per source and prior, one line per number of steps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(name, prior) for name, result in sources.items() for prior in PRIORS
              if isinstance(result, dict) and prior in result]
    fig, axes = plt.subplots(1, max(len(panels), 1), figsize=(4.2 * max(len(panels), 1), 3.6),
                             squeeze=False)
    for ax, (name, prior) in zip(axes[0], panels, strict=False):
        points = sources[name][prior]["points"]
        for k in sorted({p["consecutive_steps"] for p in points}):
            mine = [p for p in points if p["consecutive_steps"] == k]
            x = [max(p["false_alarms_per_vehicle_hour"] or 0.0, 0.1) for p in mine]
            line, = ax.plot(x, [p["announced_lead_ge"]["1s"] for p in mine], marker="o",
                            markersize=3, label=f"{k} step{'s' if k > 1 else ''}")
            ax.plot(x, [p["announced_lead_ge"]["2s"] for p in mine], linestyle=":",
                    color=line.get_color())
        ax.axvline(max_fa, color="grey", linewidth=0.8)
        ax.set_xscale("log")
        ax.set_ylim(0, 1)
        ax.set_title(f"{name}, {prior} prior", fontsize=9)
        ax.set_xlabel("false alarms per vehicle-hour (0 drawn at 0.1)")
    axes[0][0].set_ylabel("share announced ≥ 1 s (solid), ≥ 2 s (dotted)")
    axes[0][0].legend(frameon=False, fontsize=8)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=120, bbox_inches="tight")
    plt.close(fig)


@app.command()
def main(
    models: Path = typer.Option(ROOT / "models", help="Directory with ae/ and mcbe/."),
    params: Path = typer.Option(ROOT / "params.yaml", help="params.yaml to read."),
    raw: Path = typer.Option(ROOT / "data" / "raw", help="Simulated recordings (download)."),
    windows: Path = typer.Option(ROOT / "data" / "windows", help="Window files (preprocess)."),
    simulated: bool = typer.Option(True, help="Also the simulated test stream."),
    thresholds: list[float] = typer.Option(DEFAULT_THRESHOLDS, help="Decision thresholds."),
    steps: list[int] = typer.Option(DEFAULT_STEPS, help="Consecutive steps."),
    bootstrap: int = typer.Option(200, help="Bootstrap resamples per point."),
    max_fa: float = typer.Option(10.0, help="False alarms per vehicle-hour of the headline."),
    note: str = typer.Option("", help="A remark recorded in the result (e.g. which models)."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "operating_curve.json"),
) -> None:
    """Operating curves of the real sample and the simulated test stream, both priors."""
    all_params = yaml.safe_load(params.read_text())
    base, transfer, live = (parse_section(SECTIONS[name], all_params.get(name), name)
                            for name in ("base", "transfer", "live"))
    started = time.perf_counter()
    predictor = Predictor.load(models)
    options = {"horizon_frames": predictor.preprocess.horizon_frames,
               "lead_thresholds_s": (1.0, 2.0), "bootstrap_resamples": bootstrap,
               "bootstrap_level": live.bootstrap_level, "seed": base.seed}
    sources: dict[str, object] = {
        "real": curves(real_stream(predictor, base.seed, transfer.sample or None), predictor,
                       thresholds, steps, options, max_fa)}
    typer.echo(f"real: {sources['real']['windows']} windows", err=True)  # type: ignore[index]
    missing = [p for p in (windows, raw, *(windows / f"{s}.parquet" for s in base.sites))
               if not p.exists()]
    if not simulated:
        sources["simulated"] = "not run (--no-simulated)"
    elif missing:
        sources["simulated"] = f"not run: {', '.join(map(shown_path, missing))} missing"
    else:
        vehicles = test_vehicle_keys(windows, base.sites)
        stream = simulated_stream(predictor, raw, base.sites, vehicles, base.seed,
                                  echo=lambda line: typer.echo(line, err=True))
        sources["simulated"] = curves(stream, predictor, thresholds, steps, options, max_fa)
    write_json({"models": shown_path(models), "note": note, "seed": base.seed,
                "training_prior": predictor.ensemble.training_prior_.round(6).tolist(),
                "data_prior": predictor.ensemble.data_prior_.round(6).tolist(),
                "max_false_alarms_per_vehicle_hour": max_fa, "thresholds": thresholds,
                "consecutive_steps": steps, "bootstrap_resamples": bootstrap,
                "sources": sources, "seconds": round(time.perf_counter() - started, 1)}, out)
    write_figure({k: v for k, v in sources.items() if isinstance(v, dict)},
                 out.with_suffix(".png"), max_fa)
    typer.echo(f"→ {out}", err=True)


if __name__ == "__main__":
    app()
