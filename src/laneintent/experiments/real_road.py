"""The ``transfer`` stage's computation: the real sample scored five ways, the fidelity report
and the figures.

:func:`score_reference` windows the real reference sample as recorded, with raw NGSIM's
tracking noise added, with a heavy stress-test noise, and each noisy one under the input
smoothing, and scores each with the trained models
(:func:`laneintent.experiments.transfer.score_windows`); :func:`transfer_result` is what
``transfer.json`` holds. :func:`fidelity_of` compares the training site's windows and
trajectories with the sample (:mod:`laneintent.evaluation.fidelity`): ``fidelity.json``.
:func:`write_transfer_figures` draws the detection-vs-TTLC and fidelity figures.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from laneintent.config import (
    AddedNoiseConfig,
    AETrainConfig,
    EvaluateConfig,
    MCBEConfig,
    PreprocessConfig,
    TransferConfig,
)
from laneintent.data.reference import REFERENCE_SITE, load_raw_rows, reference_geometry
from laneintent.data.sources import Recording
from laneintent.data.stats import trajectory_figures
from laneintent.data.windows.io import WindowSet, load_window_set
from laneintent.evaluation.fidelity import (
    compare_lateral_motion,
    compare_moves,
    compare_profiles,
    direction_balance,
    fidelity_report,
    neighbour_measures,
    noise_shift,
    partial_lanes,
    window_measures,
)
from laneintent.evaluation.fidelity.noise import table_lateral_noise
from laneintent.evaluation.paper import LANE_CHANGE_EVENTS
from laneintent.evaluation.plots import (
    transfer_detection_rows,
    write_fidelity_figure,
    write_profile_figure,
    write_transfer_data,
    write_transfer_figure,
)
from laneintent.experiments.ae_svm import load_shared_encoder, member_probabilities
from laneintent.experiments.transfer import (
    headline,
    reference_windows,
    score_windows,
    table_events,
    table_lateral_motion,
    table_moves,
    table_profiles,
    table_vehicle_hours,
    trajectory_measures,
    with_added_noise,
)
from laneintent.models.archive import load_ensemble


def compared_site(sites: tuple[str, ...]) -> str:
    """The site whose training data is compared with the real sample: US-101 when trained on
    it (the sample's site), else the first of ``base.sites`` (e.g. highD: the dataset shift)."""
    return REFERENCE_SITE if REFERENCE_SITE in sites else sites[0]


@dataclass(frozen=True)
class TransferConfigs:
    """The configuration sections the transfer computation reads besides ``base``."""

    preprocess: PreprocessConfig
    train_ae: AETrainConfig
    mcbe: MCBEConfig
    evaluate: EvaluateConfig
    transfer: TransferConfig


NOISY_VARIANTS = {"noisy": "added_noise", "heavy": "heavy_noise"}
"""The noisy variants of the sample and the ``transfer`` setting of each one's noise: raw
NGSIM's level (fitted) and the stress test."""


def score_reference(sample: Recording, ae: Path, mcbe: Path, seed: int,
                    configs: TransferConfigs) -> tuple[dict[str, dict], dict[str, WindowSet]]:
    """The sample's windows scored as recorded (``clean``), with raw NGSIM's tracking noise
    added (``noisy``: ``transfer.added_noise``) and with the stress test's (``heavy``:
    ``transfer.heavy_noise``), and each noisy one under ``transfer.input_smoothing``
    (``noisy_smoothed``, ``heavy_smoothed``: the same model, only its input smoothed).

    Returns the :func:`score_windows` result and the windows, per variant.
    """
    geometry = reference_geometry()
    smoothed_input = dataclasses.replace(configs.preprocess,
                                         smoothing=configs.transfer.input_smoothing)
    variants = {"clean": (sample.table, configs.preprocess)}
    for name, setting in NOISY_VARIANTS.items():
        noisy = with_added_noise(sample.table, getattr(configs.transfer, setting), seed)
        variants[name] = (noisy, configs.preprocess)
        variants[f"{name}_smoothed"] = (noisy, smoothed_input)
    encoder = load_shared_encoder(ae, configs.mcbe, configs.train_ae)
    ensemble = load_ensemble(mcbe)
    scored, windowed = {}, {}
    for name, (table, preprocess) in variants.items():
        windowed[name] = reference_windows(table, geometry, preprocess, seed)
        proba = member_probabilities(ensemble, windowed[name], configs.mcbe, encoder)
        scored[name] = score_windows(windowed[name], proba, configs.evaluate,
                                     configs.evaluate.event_thresholds_s, seed, "transfer")
    return scored, windowed


def lateral_noise_of(sample: Recording, config: TransferConfig, seed: int
                     ) -> dict[str, dict[str, object]]:
    """Lane keepers' lateral tracking noise (:func:`table_lateral_noise`) of the shipped raw
    NGSIM rows (the target of ``transfer.added_noise``), of the sample as recorded and of each
    noisy variant's trajectories, drawn as :func:`score_reference` draws them."""
    measures = {"raw_ngsim_rows": table_lateral_noise(load_raw_rows().table),
                "clean": table_lateral_noise(sample.table)}
    for name, setting in NOISY_VARIANTS.items():
        measures[name] = table_lateral_noise(
            with_added_noise(sample.table, getattr(config, setting), seed))
    return measures


def _noise(noise: AddedNoiseConfig) -> dict[str, float]:
    return {"lateral_m": noise.lateral_m, "longitudinal_m": noise.longitudinal_m,
            "correlation_s": noise.correlation_s, "jitter_m": noise.jitter_m}


def transfer_result(sample: Recording, config: TransferConfig, scored: dict[str, dict],
                    simulated_accuracy: float,
                    lateral_noise: dict[str, dict[str, object]] | None = None
                    ) -> dict[str, object]:
    """The transfer stage's details (``metrics/details/transfer.json``): the sample, the
    summary figures per variant, the added noises, the lane keepers' lateral noise per
    variant (``lateral_noise``: :func:`lateral_noise_of`), and everything
    :func:`score_windows` reports per variant."""
    clean = scored["clean"]
    return {
        "sample": {
            "site": sample.site,
            "file": config.sample or "laneintent/data/reference/us101-excerpt.txt.gz",
            "rows": sample.table.num_rows,
            "vehicles": int(len(np.unique(sample.table.column("vehicle_id").to_numpy()))),
        },
        "summary": {
            "real": headline(clean),
            "real_noisy": headline(scored["noisy"]),
            "real_noisy_smoothed": headline(scored["noisy_smoothed"]),
            "real_heavy": headline(scored["heavy"]),
            "real_heavy_smoothed": headline(scored["heavy_smoothed"]),
            "simulated_accuracy": simulated_accuracy,
            "accuracy_gap": simulated_accuracy - clean["balanced"]["multiclass"]["accuracy"],
        },
        "added_noise": _noise(config.added_noise),
        "heavy_noise": _noise(config.heavy_noise),
        "input_smoothing": dataclasses.asdict(config.input_smoothing),
        **({"lateral_noise": lateral_noise} if lateral_noise is not None else {}),
        **scored,
    }


def fidelity_of(windows: Path, recordings: list[Path], totals: dict[str, dict[str, float]],
                site: str, sample: Recording, real_windows: dict[str, WindowSet],
                configs: TransferConfigs, seed: int) -> tuple[dict, dict, dict, dict]:
    """``(report, simulated measures, real measures, lane-change profile)``: ``site``'s
    windows and trajectories against the sample (``real_windows``: clean and noisy).

    ``windows``: the window directory (preprocess); ``recordings``: ``site``'s trajectory
    tables (download); ``totals``: per site, the lane changes and vehicles of the download
    stage's details.
    """
    preprocess, settings = configs.preprocess, configs.evaluate
    simulated_windows = load_window_set([windows / f"{site}.parquet"], None)
    real_figures = trajectory_figures(sample.table, reference_geometry())
    ours = totals[site]
    changes = ours["lane_changes_left"] + ours["lane_changes_right"]
    direction = direction_balance(
        {name: (int(t["lane_changes_left"]), int(t["lane_changes_right"]))
         for name, t in totals.items()},
        {REFERENCE_SITE: (real_figures["lane_changes_left"],
                          real_figures["lane_changes_right"])},
        LANE_CHANGE_EVENTS)
    simulated_measures = window_measures(simulated_windows, preprocess.synthetic_ahead_m)
    real_measures = window_measures(real_windows["clean"], preprocess.synthetic_ahead_m)
    geometry = reference_geometry()
    local_y = sample.table.column("local_y").to_numpy()
    span = (float(local_y.min()), float(local_y.max()))
    simulated = trajectory_measures(recordings,
                                    preprocess.min_dwell_frames, span)
    real_hours = table_vehicle_hours(sample.table, geometry.interim_lanes)
    # How long each side watches a vehicle: the per-vehicle figures compare only as far as
    # these agree (the real excerpts: seconds; the simulated section: its whole length).
    per_vehicle = {
        "simulated": round(changes / ours["vehicles"], 4) if ours["vehicles"] else 0.0,
        "real": real_figures["lane_changes_per_vehicle"],
        "simulated_observed_s_per_vehicle": round(
            3600 * simulated.vehicle_hours["whole_section"] / ours["vehicles"], 1)
        if ours["vehicles"] else None,
        "real_observed_s_per_vehicle": round(3600 * real_hours
                                             / real_figures["vehicles"], 1),
    }
    real_events = table_events(sample.table, geometry.interim_lanes, preprocess.min_dwell_frames)
    profile = compare_profiles(
        simulated.profiles,
        table_profiles(sample.table, geometry.interim_lanes, preprocess.min_dwell_frames,
                       real_events),
        resamples=settings.bootstrap_resamples, level=settings.bootstrap_level, seed=seed)
    moves = None
    if site == REFERENCE_SITE:  # lane ids of another road do not compare with US-101's
        real_moves = table_moves(sample.table, geometry.interim_lanes,
                                 preprocess.min_dwell_frames, events=real_events)
        moves = {"sample_span_m": [round(span[0], 1), round(span[1], 1)],
                 **{name: compare_moves(counts, real_moves, partial_lanes(geometry),
                                        settings.bootstrap_level,
                                        (simulated.vehicle_hours[name], real_hours))
                    for name, counts in simulated.moves.items()}}
    report = fidelity_report(simulated_measures, real_measures, per_vehicle, direction, profile,
                             moves, (neighbour_measures(simulated_windows),
                                     neighbour_measures(real_windows["clean"])),
                             compare_lateral_motion(
                                 simulated.lateral,
                                 table_lateral_motion(sample.table, geometry.interim_lanes,
                                                      real_events),
                                 resamples=settings.bootstrap_resamples,
                                 level=settings.bootstrap_level, seed=seed))
    # Why the added noise raises LK false alarms, and what smoothing the input leaves of it:
    # the |v_y| lane keepers show the classifier.
    variants = {"real": real_measures["lk_abs_v_y"]}
    for name in ("noisy", "noisy_smoothed", "heavy", "heavy_smoothed"):
        variants[f"real_{name}"] = window_measures(real_windows[name],
                                                   preprocess.synthetic_ahead_m)["lk_abs_v_y"]
    report["added_noise_lk_abs_v_y"] = noise_shift(simulated_measures["lk_abs_v_y"], variants)
    return {"compared_site": site, **report}, simulated_measures, real_measures, profile


def write_transfer_figures(plots: Path, simulated_result: dict, scored: dict[str, dict],
                           simulated_measures: dict, real_measures: dict, profile: dict,
                           site: str) -> None:
    """The detection-vs-TTLC data and figure, and the fidelity figure, under ``plots``."""
    rows = transfer_detection_rows(simulated_result["detection"],
                                   scored["clean"]["balanced"]["detection"],
                                   scored["noisy"]["balanced"]["detection"])
    write_transfer_data(rows, plots / "transfer_detection.csv")
    write_transfer_figure(rows, plots / "transfer_lc_probability_vs_ttlc.png",
                          "Simulated test set vs real US-101")
    title = ("Simulated US-101 vs real US-101 sample" if site == REFERENCE_SITE
             else f"Training data ({site}) vs real US-101 sample")
    write_fidelity_figure(simulated_measures, real_measures, plots / "fidelity.png", title)
    write_profile_figure(profile, plots / "fidelity_profile.png",
                         f"Lane changes' lateral speed around the crossing: {title.lower()}")
