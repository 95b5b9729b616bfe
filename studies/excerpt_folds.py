"""A calibration change judged by leave-one-excerpt-out on the real sample -> excerpt_folds.json.

Written as a JSON under ``studies/results/``.

A study run by hand: the decision protocol for a change of the simulation's calibration (or
of anything else trained on simulated data and judged on the real US-101 sample). The models
never see the sample; what the sample decides is whether to adopt the change. With 13
scoreable lane changes in 9 excerpts, one excerpt's few events can carry a pooled
difference, so the decision must survive leaving any one excerpt out:

- **folds**: fold ``k`` is the sample without excerpt ``k`` (8 of 9 excerpts). Per fold and per
  cell: recall of LCL, LK and LCR on the fold's windows, their mean (the macro recall, the
  expected accuracy on a class-balanced subset; deterministic, where the ``transfer`` stage's
  balanced accuracy draws one subset) and the LK false-alarm rate (1 - LK recall).
- **pooled**: the same figures over all 9 excerpts.
- **held out**: the same figures on excerpt ``k`` alone (a class it lacks is left out).
- **paired by seed**: variant - baseline per seed (one trained cell of each per ``base.seed``,
  the same simulated recordings for both where the change leaves the simulation alone), the
  mean over seeds with a 95 % t interval; per fold, the seed mean of the difference.
- **the rule**: adopt when the pooled macro recall's seed-mean difference is > 0 and the LCR
  recall difference is >= 0 in most folds (more than half); both conditions are reported
  separately, with the per-fold table, so a reader can apply a stricter rule.

Excerpts are read from the vehicle ids: the shipped sample numbers its vehicles scenario x
1000 + ordinal (``laneintent/data/reference/README.md``), ``--excerpt-divisor`` for another
layout. Cells are those of ``transfer_diff.py`` (a ``seed_spread.py --workdir`` cell or a
checkout after ``dvc repro``)::

    python studies/excerpt_folds.py \\
        --baseline /tmp/spread/data-0-*/model-0 ... --variant /tmp/variant/data-0-*/model-0 ... \\
        --out studies/results/excerpt_folds_<change>.json
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import typer
from transfer_diff import paired_predictions

from laneintent.artifacts import write_json
from laneintent.data.labels import CLASS_NAMES
from laneintent.data.reference import load_reference_sample
from laneintent.experiments.claims.stats import t_interval

ROOT = Path(__file__).resolve().parents[1]
app = typer.Typer(add_completion=False, help=__doc__)
FIGURES = ("macro_recall", "recall_LCL", "recall_LK", "recall_LCR", "lk_false_alarm_rate")


def figures(labels: np.ndarray, predicted: np.ndarray) -> dict[str, float | None]:
    """Per-class recall, their mean over the classes present, and the LK false-alarm rate of
    ``predicted`` ``(N,)`` against ``labels`` ``(N,)``; ``None`` for a class with no window."""
    recall: dict[str, float | None] = {}
    for code, name in enumerate(CLASS_NAMES):
        mine = labels == code
        recall[name] = float(np.mean(predicted[mine] == code)) if mine.any() else None
    present = [value for value in recall.values() if value is not None]
    lk = recall["LK"]
    return {"macro_recall": float(np.mean(present)) if present else None,
            **{f"recall_{name}": value for name, value in recall.items()},
            "lk_false_alarm_rate": None if lk is None else 1.0 - lk}


def excerpt_of(vehicles: np.ndarray, divisor: int) -> np.ndarray:
    """Excerpt number ``(N,)`` of each window's vehicle key: the id after the last ``/`` (the
    windows' keys are ``site/recording/id``) divided by ``divisor``, rounded down."""
    ids = [int(str(key).rsplit("/", 1)[-1]) for key in np.asarray(vehicles)]
    return np.asarray(ids, dtype=np.int64) // divisor


def paired(before: list[dict], after: list[dict]) -> dict[str, dict]:
    """Per figure over the seeds: both means, the per-seed difference (seeds where both have
    the figure) and its mean with a 95 % t interval."""
    result = {}
    for name in FIGURES:
        pairs = [(b[name], a[name]) for b, a in zip(before, after, strict=True)
                 if b[name] is not None and a[name] is not None]
        diff = [a - b for b, a in pairs]
        mean, low, high = t_interval(diff)
        result[name] = {"baseline": t_interval([b for b, _ in pairs])[0],
                        "variant": t_interval([a for _, a in pairs])[0],
                        "difference": mean, "low": low, "high": high,
                        "per_seed": diff}
    return result


def fold_table(labels: np.ndarray, excerpt: np.ndarray, before: np.ndarray,
               after: np.ndarray) -> dict[str, object]:
    """Pooled, leave-one-excerpt-out and held-out figures of the baseline's and the variant's
    predictions ``(S, N)`` (one row per seed), paired by seed."""
    def scored(mask: np.ndarray) -> dict[str, dict]:
        return paired([figures(labels[mask], row[mask]) for row in before],
                      [figures(labels[mask], row[mask]) for row in after])

    everything = np.ones(len(labels), dtype=bool)
    folds, held_out = {}, {}
    for k in np.unique(excerpt):
        name = str(int(k))
        folds[name] = scored(excerpt != k)
        held_out[name] = {"n_windows": int(np.sum(excerpt == k)),
                          "class_counts": {c: int(np.sum(labels[excerpt == k] == i))
                                           for i, c in enumerate(CLASS_NAMES)},
                          **scored(excerpt == k)}
    pooled = scored(everything)
    lcr = [fold["recall_LCR"]["difference"] for fold in folds.values()]
    lcr_not_hurt = sum(d is not None and d >= 0 for d in lcr)
    gain = pooled["macro_recall"]["difference"]
    return {
        "pooled": pooled, "folds": folds, "held_out": held_out,
        "decision": {
            "pooled_macro_recall_gain": gain,
            "folds_lcr_recall_not_lower": lcr_not_hurt, "n_folds": len(folds),
            "adopt": bool(gain is not None and gain > 0 and lcr_not_hurt * 2 > len(folds)),
            "rule": "pooled macro recall higher (seed mean) and LCR recall not lower in more "
                    "than half of the leave-one-excerpt-out folds",
        },
    }


@app.command()
def main(
    baseline: list[Path] = typer.Option(..., help="A trained cell of the baseline "
                                        "configuration (repeatable, one per seed)."),
    variant: list[Path] = typer.Option(..., help="A trained cell of the variant, of the same "
                                       "seeds (repeatable)."),
    excerpt_divisor: int = typer.Option(1000, min=1, help="Excerpt of a window = its vehicle "
                                        "id // this (the shipped sample's numbering)."),
    label: str = typer.Option("", help="What the variant changes (recorded in the result)."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "excerpt_folds.json"),
) -> None:
    """Score both configurations' cells on the real sample; judge the change fold by fold."""
    started = time.perf_counter()
    sample = load_reference_sample()
    seeds, windows, before, after = paired_predictions(baseline, variant, sample)
    excerpt = excerpt_of(windows.vehicles, excerpt_divisor)
    table = fold_table(windows.labels, excerpt, before, after)
    write_json({"study": "leave-one-excerpt-out comparison of two configurations on the real "
                         "sample, variant - baseline paired by seed",
                "variant": label, "seeds": seeds, "n_windows": int(len(windows)),
                "class_counts": windows.class_counts(),
                "excerpts": sorted(int(k) for k in np.unique(excerpt)),
                **table, "wall_s": round(time.perf_counter() - started, 1)}, out)
    decision = table["decision"]
    typer.echo(f"pooled macro recall {decision['pooled_macro_recall_gain']:+.4f}; LCR recall "
               f"not lower in {decision['folds_lcr_recall_not_lower']} of "
               f"{decision['n_folds']} folds; adopt: {decision['adopt']} → {out}", err=True)


if __name__ == "__main__":
    app()
