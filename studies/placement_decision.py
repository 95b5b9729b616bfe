"""Which encoder placement is the default: per-seed paired comparison -> placement_decision.json.

Written to ``studies/results/placement_decision.{json,md}``.

A study run by hand. Reads two ``laneintent claims`` results made on the same seeds, one per
``mcbe.encoder_placement`` (``shared`` and ``per_learner``), e.g. from two
``studies/seed_spread.py --paired --claims-dir`` grids over the same data seeds::

    python studies/seed_spread.py --paired --data-seeds 0 ... --data-seeds 4 \\
        --workdir /tmp/spread --claims-dir /tmp/claims-shared
    python studies/seed_spread.py --paired --data-seeds 0 ... --data-seeds 4 \\
        --workdir /tmp/spread --claims-dir /tmp/claims-per-learner \\
        --baselines-from /tmp/claims-shared --set mcbe.encoder_placement=per_learner
    laneintent claims --metrics-dir /tmp/claims-shared --out-json /tmp/shared.json \\
        --out-md /tmp/shared.md
    laneintent claims --metrics-dir /tmp/claims-per-learner --out-json /tmp/per_learner.json \\
        --out-md /tmp/per_learner.md
    python studies/placement_decision.py /tmp/shared.json /tmp/per_learner.json \\
        --shared-runs /tmp/claims-shared --per-learner-runs /tmp/claims-per-learner

With the run directories (``seed-N/`` with ``params.yaml`` and ``evaluate.json``, as
``--claims-dir`` writes them) the simulated test set's figures join the measures: the
multiclass accuracy, the recall of each class and the adopted F1 of ``evaluate``.

Per measure (every claim and every real-road figure the two results have in common): each
placement's mean over seeds, the per-seed difference per_learner - shared (seeds paired: the
same simulated recordings and the same ``base.seed``), its mean with a 95 % t interval, and
in how many seeds per_learner is better. A measure's *better* direction is the claim's
expected sign (``> 0``: larger is better) or the real-road target's comparison (``>=``: larger;
``<=``: smaller). The rule of the decision: per_learner becomes the default when no measure's
interval lies entirely on the worse side (it is at least as good on every measure within its
interval); otherwise the measures that keep ``shared`` are named with their difference.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

from laneintent.artifacts import write_json, write_text
from laneintent.experiments.claims.stats import AT_LEAST, AT_MOST, NEGATIVE, POSITIVE, t_interval

ROOT = Path(__file__).resolve().parents[1]
app = typer.Typer(add_completion=False, help=__doc__)

LARGER, SMALLER = "larger", "smaller"
DIRECTION = {POSITIVE: LARGER, NEGATIVE: SMALLER, AT_LEAST: LARGER, AT_MOST: SMALLER}


def measures(result: dict) -> dict[str, dict]:
    """``{name: {"title", "better", "seeds", "values"}}`` of a claims result: every claim
    with per-seed values and every real-road measure."""
    found: dict[str, dict] = {}
    for name, claim in result.items():
        if isinstance(claim, dict) and "values" in claim and claim.get("expected") in DIRECTION:
            found[name] = {"title": claim["title"], "better": DIRECTION[claim["expected"]],
                           "seeds": claim["seeds"], "values": claim["values"],
                           "unit": claim.get("unit")}
    for name, measure in result.get("real_road", {}).get("measures", {}).items():
        if measure.get("comparison") in DIRECTION:
            found[f"real_{name}"] = {"title": f"real sample: {measure['title']}",
                                     "better": DIRECTION[measure["comparison"]],
                                     "seeds": result["seeds"], "values": measure["values"],
                                     "unit": measure.get("unit")}
    return found


SIMULATED = {  # name: (title, path in evaluate.json)
    "simulated_accuracy": ("simulated test: multiclass accuracy", ("multiclass", "accuracy")),
    "simulated_recall_LCL": ("simulated test: LCL recall", ("multiclass", "recall", "LCL")),
    "simulated_recall_LK": ("simulated test: LK recall", ("multiclass", "recall", "LK")),
    "simulated_recall_LCR": ("simulated test: LCR recall", ("multiclass", "recall", "LCR")),
    "simulated_adopted_f1": ("simulated test: adopted F1", ("adopted", "f1")),
}


def simulated_measures(runs: Path) -> dict[str, dict]:
    """The :data:`SIMULATED` figures of every ``seed-N/evaluate.json`` under ``runs``, in
    :func:`measures`' shape (larger is better for all of them)."""
    import yaml

    seeds, documents = [], []
    for run in sorted(runs.glob("seed-*")):
        params, evaluate = run / "params.yaml", run / "evaluate.json"
        if not (params.is_file() and evaluate.is_file()):
            raise typer.BadParameter(f"{run}: no params.yaml and evaluate.json")
        seeds.append(int(yaml.safe_load(params.read_text())["base"]["seed"]))
        documents.append(json.loads(evaluate.read_text()))
    found = {}
    for name, (title, path) in SIMULATED.items():
        values = []
        for document in documents:
            value = document
            for key in path:
                value = value[key]
            values.append(float(value))
        found[name] = {"title": title, "better": LARGER, "seeds": seeds, "values": values,
                       "unit": path[-1] if path[-1] in ("accuracy", "f1") else "recall"}
    return found


def compare(shared: dict, per_learner: dict) -> dict[str, dict]:
    """Per measure both: the means and the paired per_learner - shared difference."""
    a, b = measures(shared), measures(per_learner)
    a.update(shared.get("_simulated", {}))
    b.update(per_learner.get("_simulated", {}))
    rows: dict[str, dict] = {}
    for name in [n for n in a if n in b]:
        by_seed_a = dict(zip(a[name]["seeds"], a[name]["values"], strict=True))
        by_seed_b = dict(zip(b[name]["seeds"], b[name]["values"], strict=True))
        seeds = sorted(s for s in by_seed_a if s in by_seed_b
                       and by_seed_a[s] is not None and by_seed_b[s] is not None)
        diff = [by_seed_b[s] - by_seed_a[s] for s in seeds]
        mean, low, high = t_interval(diff)
        better = a[name]["better"]
        sign = 1.0 if better == LARGER else -1.0
        # "worse" needs the whole interval on the worse side of 0; no interval, no verdict.
        worse = (low is not None and high is not None
                 and ((high < 0) if better == LARGER else (low > 0)))
        rows[name] = {
            "title": a[name]["title"], "unit": a[name]["unit"], "better": better,
            "seeds": seeds,
            "shared_mean": t_interval([by_seed_a[s] for s in seeds])[0],
            "per_learner_mean": t_interval([by_seed_b[s] for s in seeds])[0],
            "difference": {"values": diff, "mean": mean, "low": low, "high": high},
            "seeds_per_learner_better": int(sum(sign * d > 0 for d in diff)),
            "per_learner_worse": worse,
        }
    return rows


def decision(rows: dict[str, dict]) -> dict[str, object]:
    """The rule of the module docstring applied to :func:`compare`'s rows."""
    keeping = [name for name, row in rows.items() if row["per_learner_worse"]]
    return {"default": "shared" if keeping else "per_learner",
            "measures_keeping_shared": keeping,
            "rule": "per_learner unless the 95 % interval of a paired difference lies "
                    "entirely on the worse side of 0"}


def _f(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:+.{digits}f}"


def markdown(rows: dict[str, dict], result: dict[str, object], n_seeds: int) -> str:
    lines = [f"# Encoder placement: per_learner − shared, {n_seeds} paired seeds", "",
             "| measure | better | shared | per_learner | difference [95 %] | "
             "seeds per_learner better |", "|---|---|---|---|---|---|"]
    for row in rows.values():
        d = row["difference"]
        lines.append(
            f"| {row['title']} | {row['better']} | {_f(row['shared_mean'])} | "
            f"{_f(row['per_learner_mean'])} | {_f(d['mean'])} [{_f(d['low'])}, "
            f"{_f(d['high'])}] | {row['seeds_per_learner_better']} / {len(row['seeds'])} |")
    keeping = result["measures_keeping_shared"]
    lines += ["", f"Default by the rule ({result['rule']}): **{result['default']}**"
              + (f"; kept by {', '.join(keeping)}." if keeping else ".")]
    return "\n".join(lines) + "\n"


@app.command()
def main(
    shared: Path = typer.Argument(..., help="laneintent claims JSON of the shared placement."),
    per_learner: Path = typer.Argument(..., help="... of the per_learner placement."),
    shared_runs: Path | None = typer.Option(None, help="Run directories of the shared "
                                            "placement (seed-N/), for the simulated figures."),
    per_learner_runs: Path | None = typer.Option(None, help="... of per_learner."),
    out: Path = typer.Option(ROOT / "studies" / "results" / "placement_decision.json"),
) -> None:
    """Paired comparison of the two placements and the default it gives."""
    a, b = (json.loads(path.read_text()) for path in (shared, per_learner))
    if (shared_runs is None) != (per_learner_runs is None):
        raise typer.BadParameter("--shared-runs and --per-learner-runs go together")
    if shared_runs is not None and per_learner_runs is not None:
        a["_simulated"] = simulated_measures(shared_runs)
        b["_simulated"] = simulated_measures(per_learner_runs)
    for label, res, expected in (("shared", a, "shared"), ("per_learner", b, "per_learner")):
        placement = res.get("where", {}).get("mcbe.encoder_placement", expected)
        if placement != expected:
            raise typer.BadParameter(f"{label} result was made with "
                                     f"mcbe.encoder_placement={placement}")
    rows = compare(a, b)
    if not rows:
        raise typer.BadParameter("the two results have no measure with per-seed values in "
                                 "common")
    result = decision(rows)
    n_seeds = max(len(row["seeds"]) for row in rows.values())
    write_json({"study": "encoder placement: paired per-seed comparison",
                "inputs": [shared.name, per_learner.name], "n_seeds": n_seeds,
                "measures": rows, "decision": result}, out)
    write_text(markdown(rows, result, n_seeds), out.with_suffix(".md"))
    typer.echo(f"default: {result['default']} → {out}", err=True)


if __name__ == "__main__":
    app()
