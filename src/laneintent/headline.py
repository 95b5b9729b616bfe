"""Headline figures: what DVC shows of each stage's results.

Every stage that reports results writes two JSON files: its *details* (everything it
measured, ``metrics/details/<name>.json``, a plain output) and its *headline*
(``metrics/<name>.json``, the file ``dvc.yaml`` declares as a metric, so that ``dvc metrics
show``, ``dvc exp show`` and ``dvc metrics diff`` list only these). The headline is a subset
of the details with the same key paths: a key such as ``multiclass.recall.LCR`` means the
same in both, and code that reads a figure reads it from either.

:data:`HEADLINE_KEYS` lists, per file, the dotted key paths of its headline; ``*`` matches
every key at that level (e.g. every site, every model). No clock is a headline: timings stay
in the details (and in ``baselines_timings.json``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from laneintent.artifacts import atomic_path, write_json

_CLASSES = ("LCL", "LK", "LCR")

HEADLINE_KEYS: Mapping[str, tuple[str, ...]] = {
    "download": ("source", "sites.*.total.vehicles", "sites.*.total.lane_changes_left",
                 "sites.*.total.lane_changes_right"),
    "preprocess": tuple(f"sites.*.windows.{c}" for c in _CLASSES),
    "train_mcbe": ("n_members", "bag_size"),
    "baselines": ("models.*.accuracy", "models.*.f1", "models.*.lk_recall"),
    "imbalance": ("methods.*.multiclass.accuracy",),
    "evaluate": (
        "n_members", "n_windows", "multiclass.accuracy",
        *(f"multiclass.recall.{c}" for c in _CLASSES),
        *(f"multiclass.precision.{c}" for c in _CLASSES),
        "adopted.precision", "adopted.recall", "adopted.f1",
        "bootstrap.accuracy.low", "bootstrap.accuracy.high",
        "detection.ensemble.earliest_detection_s", "detection.member.earliest_detection_s",
        "events.n_events", "events.median_lead_s", "events.flagged.ttlc_ge_1s",
    ),
    "generalize": ("skipped", "*.*.accuracy"),
    "transfer": (
        "summary.real.*", "summary.simulated_accuracy", "summary.accuracy_gap",
        *(f"summary.real_{variant}.balanced_accuracy"
          for variant in ("noisy", "noisy_smoothed", "heavy", "heavy_smoothed")),
        "clean.balanced.bootstrap.accuracy.low", "clean.balanced.bootstrap.accuracy.high",
        "clean.events.n_events",
    ),
    "fidelity": (
        "compared_site",
        "lane_changes_per_vehicle.real", "lane_changes_per_vehicle.simulated",
        "lane_change_moves.whole_section.events_per_vehicle_hour.all.real.rate",
        "lane_change_moves.whole_section.events_per_vehicle_hour.all.simulated.rate",
        *(f"measures.{m}.ks" for m in ("lk_abs_v_y", "lk_abs_lane_offset", "speed",
                                       "space_headway")),
        "vehicle_lateral.time_share_near_changes.real",
        "vehicle_lateral.time_share_near_changes.simulated",
    ),
    "live": (
        *(f"events.{k}" for k in ("lane_changes_seen", "lane_changes_announced",
                                  "median_lead_s", "median_continuous_lead_s",
                                  "false_alarms_per_vehicle_hour")),
        "events.announced_lead_ge.*",
        "events.bootstrap.median_lead_s.low", "events.bootstrap.median_lead_s.high",
        "decision.threshold", "decision.consecutive_steps",
        *(f"events.bootstrap.{k}.{b}" for k in ("false_alarms_per_vehicle_hour",
                                                "announced_lead_ge_1s") for b in ("low", "high")),
        "fixed.events.false_alarms_per_vehicle_hour", "fixed.events.announced_lead_ge.*",
        *(f"fixed.events.bootstrap.{k}.{b}" for k in ("false_alarms_per_vehicle_hour",
                                                      "announced_lead_ge_1s")
          for b in ("low", "high")),
    ),
    "operating": (
        "chosen.threshold", "chosen.consecutive_steps", "chosen.target_reached",
        "report.chosen.false_alarms_per_vehicle_hour", "report.chosen.announced_lead_ge.*",
        *(f"report.chosen.bootstrap.{k}.{b}" for k in ("false_alarms_per_vehicle_hour",
                                                       "announced_lead_ge_1s")
          for b in ("low", "high")),
        "report.fixed.false_alarms_per_vehicle_hour", "report.fixed.announced_lead_ge.1s",
        "real.chosen.false_alarms_per_vehicle_hour", "real.chosen.announced_lead_ge.1s",
        *(f"calibration.{prior}.ece" for prior in ("balanced", "data", "stream")),
    ),
}
"""Per metrics file (by stage output name), the dotted key paths of its headline."""


def _select(node: Any, parts: Sequence[str], into: dict[str, Any]) -> None:
    """Copy the leaves of ``node`` under the key path ``parts`` (``*``: every key) into
    ``into``, nested as in ``node``; a path ``node`` lacks is left out."""
    if not isinstance(node, Mapping):
        return
    head, rest = parts[0], parts[1:]
    keys = [key for key in node if isinstance(key, str)] if head == "*" else [head]
    for key in keys:
        if key not in node:
            continue
        value = node[key]
        if not rest:
            into[key] = value
            continue
        if isinstance(value, Mapping):
            branch = into.setdefault(key, {})
            _select(value, rest, branch)
            if not branch:
                del into[key]


def headline(name: str, details: Mapping[str, Any]) -> dict[str, Any]:
    """The headline of metrics file ``name`` (a key of :data:`HEADLINE_KEYS`): the values of
    ``details`` at its key paths, nested as in ``details``.

    A path the details lack (e.g. a site not configured, an experiment that was not run) is
    left out; the details always hold everything.
    """
    if name not in HEADLINE_KEYS:
        raise KeyError(f"no headline keys for metrics file {name!r}")
    selected: dict[str, Any] = {}
    for path in HEADLINE_KEYS[name]:
        _select(details, path.split("."), selected)
    return selected


def write_metrics(name: str, details: Mapping[str, Any], metrics: str | Path,
                  details_path: str | Path) -> None:
    """Write ``details`` to ``details_path`` and its :func:`headline` to ``metrics``, each
    atomically (the details first: a headline never appears without them)."""
    selected = headline(name, details)
    write_json(details, details_path)
    write_json(selected, metrics)


def write_metrics_on_exit(stack: ExitStack, name: str, details: Mapping[str, Any],
                          metrics: str | Path, details_path: str | Path) -> None:
    """As :func:`write_metrics`, but both files are written beside their targets now and
    renamed into place when ``stack`` closes (the details first), so that a stage can move them
    in together with its outputs."""
    selected = headline(name, details)
    write_json(selected, stack.enter_context(atomic_path(metrics)))
    write_json(details, stack.enter_context(atomic_path(details_path)))


def count_values(document: Any) -> int:
    """The number of scalar values (numbers, strings, booleans, nulls) in a JSON document:
    what ``dvc metrics show`` lists of it (lists count each element)."""
    if isinstance(document, Mapping):
        return sum(count_values(value) for value in document.values())
    if isinstance(document, list):
        return sum(count_values(value) for value in document)
    return 1
