"""The added noise of ``transfer``'s noisy variant, fitted to raw NGSIM rows -> raw_noise_fit.json.

Written to ``studies/results/raw_noise_fit.json``.

Targets: the tracking noise of the raw NGSIM US-101 rows shipped with the package
(``laneintent/data/reference/us101-raw-rows.csv.gz``, 8 vehicles): lane keepers' |v_y| median
and 90th percentile and the autocorrelation of their v_y at 0.1-1.0 s
(:func:`laneintent.evaluation.fidelity.noise.lateral_noise`), with a percentile bootstrap over
the 8 vehicles. Candidate: the shipped CommonRoad-derived sample with
:func:`laneintent.experiments.transfer.with_added_noise` at each grid point
(``lateral_m`` x ``correlation_s`` x ``jitter_m``), measured the same way, averaged over
``--noise-seeds`` noise draws. Loss: the squared relative misses of the two quantiles plus the
squared misses of the autocorrelation per lag. Then ``longitudinal_m`` the same way on the lane
keepers' |a_x| median and 90th percentile (the second difference of ``Local_Y``; ``v_x`` itself
is the speed), at the fitted correlation and jitter (the jitter is shared by both axes)::

    python studies/raw_noise_fit.py
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import typer

from laneintent.config import AddedNoiseConfig
from laneintent.data.reference import load_raw_rows, load_reference_sample
from laneintent.evaluation.fidelity.noise import (
    NOISE_LAGS_S,
    table_lateral_noise,
    table_longitudinal_noise,
)
from laneintent.experiments.transfer import with_added_noise

app = typer.Typer(add_completion=False)

LATERAL_M = (0.0, 0.01, 0.02, 0.03, 0.05, 0.08)
CORRELATION_S = (0.3, 0.5, 1.0, 2.0)
JITTER_M = (0.0, 0.002, 0.005, 0.01)
LONGITUDINAL_M = (0.0, 0.05, 0.1, 0.2, 0.3, 0.5, 0.8)
HEAVY = AddedNoiseConfig(lateral_m=0.15, longitudinal_m=0.3, correlation_s=1.0, jitter_m=0.05)
"""The noisy variant before this fit: kept as ``transfer.heavy_noise``."""


def lateral_figures(table: pa.Table) -> np.ndarray:
    """``(2 + L,)``: lane keepers' |v_y| p50, p90, then the autocorrelation per lag."""
    measure = table_lateral_noise(table)
    ac = [np.nan if value is None else value for value in measure["autocorrelation"]]
    return np.array([measure["abs_v_y"]["p50"], measure["abs_v_y"]["p90"], *ac], dtype=float)


def longitudinal_figures(table: pa.Table) -> np.ndarray:
    """``(2,)``: lane keepers' |a_x| p50, p90."""
    measure = table_longitudinal_noise(table)["abs_a_x"]
    return np.array([measure["p50"], measure["p90"]], dtype=float)


def lateral_residuals(figures: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Relative misses of the two quantiles, absolute misses of the autocorrelations."""
    return np.r_[(figures[:2] - target[:2]) / target[:2], figures[2:] - target[2:]]


def vehicle_bootstrap(table: pa.Table, figures, resamples: int, seed: int
                      ) -> tuple[list[float], list[float]]:
    """95 % percentile interval of ``figures(table)`` over resamples of the vehicles."""
    vehicle = table.column("vehicle_id").to_numpy()
    ids = np.unique(vehicle)
    rows = {v: np.flatnonzero(vehicle == v) for v in ids}
    rng = np.random.default_rng(seed)
    draws = []
    for _ in range(resamples):
        chosen = rng.choice(ids, size=len(ids), replace=True)
        parts = []
        for number, v in enumerate(chosen):
            part = table.take(rows[v])
            parts.append(part.set_column(part.schema.get_field_index("vehicle_id"),
                                         part.schema.field("vehicle_id"),
                                         pa.array(np.full(len(rows[v]), number + 1),
                                                  type=pa.int32())))
        draws.append(figures(pa.concat_tables(parts)))
    low, high = np.nanquantile(np.array(draws), [0.025, 0.975], axis=0)
    return [round(float(x), 4) for x in low], [round(float(x), 4) for x in high]


def noisy_mean(sample: pa.Table, noise: AddedNoiseConfig, seeds: range, figures) -> np.ndarray:
    """``figures`` of the sample with ``noise`` added, averaged over the noise ``seeds``."""
    return np.mean([figures(with_added_noise(sample, noise, seed)) for seed in seeds], axis=0)


def _r(values: np.ndarray) -> list[float]:
    return [round(float(x), 4) for x in values]


@app.command()
def main(noise_seeds: int = typer.Option(5, help="Noise draws averaged per grid point."),
         resamples: int = typer.Option(200, help="Vehicle bootstrap resamples of the targets."),
         out: Path = typer.Option(Path("studies/results/raw_noise_fit.json"))) -> None:
    """Fit ``transfer.added_noise`` to the raw rows' lane-keeper noise."""
    started = time.perf_counter()
    raw, sample = load_raw_rows().table, load_reference_sample().table
    seeds = range(noise_seeds)
    target = lateral_figures(raw)
    target_low, target_high = vehicle_bootstrap(raw, lateral_figures, resamples, 0)
    lon_target = longitudinal_figures(raw)
    lon_low, lon_high = vehicle_bootstrap(raw, longitudinal_figures, resamples, 1)
    names = ["abs_v_y_p50", "abs_v_y_p90", *(f"autocorrelation_{lag}s" for lag in NOISE_LAGS_S)]
    tried = []
    for lateral, correlation, jitter in itertools.product(LATERAL_M, CORRELATION_S, JITTER_M):
        noise = AddedNoiseConfig(lateral_m=lateral, longitudinal_m=0.0,
                                 correlation_s=correlation, jitter_m=jitter)
        figures = noisy_mean(sample, noise, seeds, lateral_figures)
        residuals = lateral_residuals(figures, target)
        tried.append({"lateral_m": lateral, "correlation_s": correlation, "jitter_m": jitter,
                      "figures": _r(figures), "loss": round(float(np.sum(residuals**2)), 5)})
    best = min(tried, key=lambda point: point["loss"])
    lon_tried = []
    for longitudinal in LONGITUDINAL_M:
        noise = AddedNoiseConfig(lateral_m=best["lateral_m"], longitudinal_m=longitudinal,
                                 correlation_s=best["correlation_s"], jitter_m=best["jitter_m"])
        figures = noisy_mean(sample, noise, seeds, longitudinal_figures)
        lon_tried.append({"longitudinal_m": longitudinal, "figures": _r(figures),
                          "loss": round(float(np.sum(((figures - lon_target)
                                                      / lon_target) ** 2)), 5)})
    lon_best = min(lon_tried, key=lambda point: point["loss"])
    fitted = AddedNoiseConfig(lateral_m=best["lateral_m"],
                              longitudinal_m=lon_best["longitudinal_m"],
                              correlation_s=best["correlation_s"], jitter_m=best["jitter_m"])
    fitted_figures = noisy_mean(sample, fitted, seeds, lateral_figures)
    result = {
        "targets": {"source": "laneintent/data/reference/us101-raw-rows.csv.gz",
                    "figures": names, "raw": _r(target),
                    "raw_ci_low": target_low, "raw_ci_high": target_high,
                    "longitudinal_figures": ["abs_a_x_p50", "abs_a_x_p90"],
                    "longitudinal_raw": _r(lon_target),
                    "longitudinal_raw_ci_low": lon_low, "longitudinal_raw_ci_high": lon_high,
                    "bootstrap": f"{resamples} resamples of the raw rows' vehicles, 95 %"},
        "sample_clean": {"lateral": _r(lateral_figures(sample)),
                         "longitudinal": _r(longitudinal_figures(sample))},
        "sample_heavy_noise": {
            "noise": HEAVY.__dict__,
            "lateral": _r(noisy_mean(sample, HEAVY, seeds, lateral_figures)),
            "longitudinal": _r(noisy_mean(sample, HEAVY, seeds, longitudinal_figures))},
        "loss": "sum of ((p - target) / target)**2 over |v_y| p50, p90 and of "
                "(r - target)**2 over the autocorrelation lags",
        "noise_seeds": noise_seeds,
        "grid": {"lateral_m": LATERAL_M, "correlation_s": CORRELATION_S,
                 "jitter_m": JITTER_M, "longitudinal_m": LONGITUDINAL_M},
        "tried": tried,
        "longitudinal_tried": lon_tried,
        "fit": {**fitted.__dict__, "lateral_figures": _r(fitted_figures),
                "lateral_residuals": _r(lateral_residuals(fitted_figures, target)),
                "loss": best["loss"],
                "longitudinal_figures": lon_best["figures"],
                "longitudinal_residuals": _r((np.array(lon_best["figures"]) - lon_target)
                                             / lon_target)},
        "wall_s": round(time.perf_counter() - started, 1),
    }
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + "\n")
    typer.echo(f"fit: {fitted} loss {best['loss']}; raw {_r(target)}; fitted "
               f"{_r(fitted_figures)}; clean {result['sample_clean']['lateral']}", err=True)


if __name__ == "__main__":
    app()
