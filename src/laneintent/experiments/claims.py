"""The paper's claims tested across seeds: per-seed values, a t interval and a verdict.

One pipeline run gives one value per claim (a difference such as "accuracy with 5 members minus
accuracy with 1", or a quantity such as a rank correlation). Runs that differ only in
``base.seed`` are repeated experiments, so their values are a sample: the claim **holds** when
the 95 % t interval of the mean across seeds lies entirely on the side the paper claims,
is **contradicted** when it lies entirely on the other side, and is **not shown** otherwise
(including when only one seed is available: no interval can be formed).

Runs come from ``dvc exp show --json`` (:func:`runs_from_exp_show`) or from plain metric files
(:func:`run_from_files`); :func:`select_runs` keeps the complete ones, one per seed,
:func:`compute_claims` builds the ``metrics/claims.json`` document and :func:`render_markdown`
its ``metrics/claims.md`` table. Nothing here reads files or runs processes: the ``laneintent
claims`` command does that.

``dvc exp show --json`` (DVC 3.x, ``dvc/repo/experiments/serialize.py``) is a list of commit
states ``{"rev", "name", "data", "error", "experiments"}``; ``data`` holds ``"timestamp"``,
``"params": {"params.yaml": {"data": {...}}}`` and ``"metrics": {"metrics/evaluate.json":
{"data": {...}}, ...}`` (a file that failed to load has ``"error"`` instead of ``"data"``);
``experiments`` is a list of ranges ``{"revs": [state, ...], "executor": {"state", ...} | null,
"name"}`` whose first ``revs`` entry is the experiment's head commit. DVC keeps only numbers and
strings of a metrics file (``dvc/repo/metrics/show.py:_extract_metrics``): lists such as
``by_members`` and the detection curves are dropped, so the full files must be read from the
experiment's Git commit (:meth:`Run.with_metrics`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import datetime
from typing import Any

import numpy as np
import scipy.stats

from laneintent.errors import DataError
from laneintent.evaluation import paper

CLAIM_FILES = ("evaluate", "imbalance", "generalize")
"""Metric files a run needs, by short name (``metrics/<name>.json`` in the pipeline)."""

DEFAULT_METRIC_PATHS = {name: f"metrics/{name}.json" for name in CLAIM_FILES}

DIRECTIONS = ("us101_to_i80", "i80_to_us101")
LC_CLASSES = ("LCL", "LCR")
LEVEL = 0.95

CS_LSTM_RECALL = {"LCL": 0.598, "LK": 0.996, "LCR": 0.431}
"""§IV: recall of Deo & Trivedi's CS-LSTM intention module, trained without balancing."""

HOLDS, NOT_SHOWN, CONTRADICTED = "holds", "not shown", "contradicted"
POSITIVE, NEGATIVE = "> 0", "< 0"

# States of a queued-experiment executor whose results are not (yet) in Git.
_UNFINISHED_STATES = frozenset({"queued", "running", "failed"})


class ClaimInputError(DataError):
    """A run's metrics are missing, lack a key or hold the wrong type; names file and key."""


@dataclass(frozen=True)
class Run:
    """The metrics of one pipeline run.

    Parameters
    ----------
    label
        How messages name the run: ``"workspace"``, ``"experiment 'x' (rev 1a2b3c4)"``, a
        directory.
    seed
        Its ``base.seed`` parameter.
    metrics
        Parsed JSON per name in :data:`CLAIM_FILES`; ``None`` where unavailable.
    paths
        Where each file lives: repository-relative for DVC runs, a file path otherwise.
    rev
        Git revision (``"workspace"`` for the working tree), ``None`` for plain files.
    timestamp
        Commit time (or file time); ``None`` when unknown, which ranks oldest.
    """

    label: str
    seed: int
    metrics: Mapping[str, Any]
    paths: Mapping[str, str] = field(default_factory=lambda: dict(DEFAULT_METRIC_PATHS))
    rev: str | None = None
    timestamp: datetime | None = None

    def where(self, name: str) -> str:
        """The file ``name`` as messages name it."""
        path = self.paths.get(name, DEFAULT_METRIC_PATHS[name])
        if self.rev is None:
            return path
        return f"{path} of {self.label}"

    def with_metrics(self, metrics: Mapping[str, Any], *,
                     timestamp: datetime | None = None) -> Run:
        """A copy with some metric files replaced (e.g. the full files read from Git)."""
        merged = {**self.metrics, **metrics}
        return replace(self, metrics=merged,
                       timestamp=self.timestamp if timestamp is None else timestamp)


@dataclass(frozen=True)
class RunInputs:
    """The numbers of one run that the claims use (see :func:`extract_inputs`)."""

    accuracy_k1: float
    accuracy_k5: float
    lk_precision_k1: float
    lk_precision_k5: float
    mcbe5_accuracy: float
    mcbe20_accuracy: float
    mcbe5_recall: Mapping[str, float]
    no_balancing_recall: Mapping[str, float]
    generalize_accuracy: Mapping[str, Mapping[str, float]]
    detection_ttlc_s: tuple[float | None, ...]
    detection_mean: tuple[float | None, ...]
    ensemble_earliest_s: float
    member_earliest_s: float
    n_members: int


@dataclass(frozen=True)
class Selection:
    """Complete runs, one per seed in seed order, with what was skipped and why."""

    runs: list[Run]
    inputs: list[RunInputs]
    notes: list[str]

    @property
    def seeds(self) -> list[int]:
        return [run.seed for run in self.runs]


# ---------------------------------------------------------------------------------------------
# Reading one run's numbers


def _trail(keys: Sequence[str | int]) -> str:
    text = ""
    for key in keys:
        text += f"[{key}]" if isinstance(key, int) else (f".{key}" if text else str(key))
    return text


def _at(obj: Any, keys: Sequence[str], where: str) -> Any:
    current = obj
    for depth, key in enumerate(keys):
        if not isinstance(current, Mapping) or key not in current:
            raise ClaimInputError(f"missing key {_trail(keys[:depth + 1])!r}", path=where)
        current = current[key]
    return current


def _as_number(value: Any, trail: str, where: str, *, allow_none: bool = False) -> float | None:
    if value is None and allow_none:
        return None
    # bool is an int subclass: a true/false where a number belongs is a malformed file.
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ClaimInputError(f"not a finite number at key {trail!r}: {value!r}", path=where)
    return float(value)


def _number(obj: Any, keys: Sequence[str], where: str) -> float:
    value = _as_number(_at(obj, keys, where), _trail(keys), where)
    assert value is not None
    return value


def _by_members(evaluate: Any, k: int, where: str) -> Mapping[str, Any]:
    entries = _at(evaluate, ["by_members"], where)
    if not isinstance(entries, list):
        raise ClaimInputError(f"not a list at key 'by_members': {type(entries).__name__}",
                              path=where)
    for entry in entries:
        if isinstance(entry, Mapping) and entry.get("n_members") == k:
            return entry
    raise ClaimInputError(f"missing key 'by_members[n_members={k}]'", path=where)


def _curve(evaluate: Any, where: str) -> tuple[tuple[float | None, ...], tuple[float | None, ...]]:
    keys = ["detection", "ensemble"]
    columns = []
    for name in ("ttlc_s", "mean"):
        values = _at(evaluate, [*keys, name], where)
        trail = _trail([*keys, name])
        if not isinstance(values, list):
            raise ClaimInputError(f"not a list at key {trail!r}: {type(values).__name__}",
                                  path=where)
        # Empty TTLC bins are written as null: keep them, the correlation skips them.
        columns.append(tuple(_as_number(v, f"{trail}[{i}]", where, allow_none=name == "mean")
                             for i, v in enumerate(values)))
    if len(columns[0]) != len(columns[1]):
        raise ClaimInputError("detection.ensemble: ttlc_s and mean differ in length "
                              f"({len(columns[0])} vs {len(columns[1])})", path=where)
    return columns[0], columns[1]


def extract_inputs(run: Run) -> RunInputs:
    """The numbers the claims need from a run's three metric files.

    Raises
    ------
    ClaimInputError
        A file is missing or lacks a key; the message names the file (and run) and the key.
    """
    files = {}
    for name in CLAIM_FILES:
        data = run.metrics.get(name)
        if not isinstance(data, Mapping):
            raise ClaimInputError("metrics not available (file missing or unreadable)"
                                  if data is None else "not a JSON object", path=run.where(name))
        files[name] = data
    evaluate, imbalance, generalize = (files[name] for name in CLAIM_FILES)
    w_eval, w_imb, w_gen = (run.where(name) for name in CLAIM_FILES)

    one, five = _by_members(evaluate, 1, w_eval), _by_members(evaluate, 5, w_eval)
    where_1 = f"{w_eval} (by_members[n_members=1])"
    where_5 = f"{w_eval} (by_members[n_members=5])"
    methods = _at(imbalance, ["methods"], w_imb)
    ttlc, mean = _curve(evaluate, w_eval)
    n_members = _number(evaluate, ["n_members"], w_eval)
    return RunInputs(
        accuracy_k1=_number(one, ["multiclass", "accuracy"], where_1),
        accuracy_k5=_number(five, ["multiclass", "accuracy"], where_5),
        lk_precision_k1=_number(one, ["multiclass", "precision", "LK"], where_1),
        lk_precision_k5=_number(five, ["multiclass", "precision", "LK"], where_5),
        mcbe5_accuracy=_number(methods, ["MCBE (5)", "multiclass", "accuracy"],
                               f"{w_imb} (methods)"),
        mcbe20_accuracy=_number(methods, ["MCBE (20)", "multiclass", "accuracy"],
                                f"{w_imb} (methods)"),
        mcbe5_recall={c: _number(methods, ["MCBE (5)", "multiclass", "recall", c],
                                 f"{w_imb} (methods)") for c in LC_CLASSES},
        no_balancing_recall={c: _number(methods, ["no balancing", "multiclass", "recall", c],
                                        f"{w_imb} (methods)") for c in LC_CLASSES},
        generalize_accuracy={d: {m: _number(generalize, [d, m, "accuracy"], w_gen)
                                 for m in ("AE-SVM5", "AE-SVM5*")} for d in DIRECTIONS},
        detection_ttlc_s=ttlc,
        detection_mean=mean,
        ensemble_earliest_s=_number(evaluate, ["detection", "ensemble", "earliest_detection_s"],
                                    w_eval),
        member_earliest_s=_number(evaluate, ["detection", "member", "earliest_detection_s"],
                                  w_eval),
        n_members=int(n_members),
    )


def seed_from_params(params: Any, where: str) -> int:
    """``base.seed`` of a parsed ``params.yaml``; :class:`ClaimInputError` naming ``where``."""
    value = _at(params, ["base", "seed"], where)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ClaimInputError(f"not an integer at key 'base.seed': {value!r}", path=where)
    return value


def run_from_files(label: str, params: Any, metrics: Mapping[str, Any],
                   paths: Mapping[str, str], *, params_path: str,
                   timestamp: datetime | None = None) -> Run:
    """A :class:`Run` from parsed files of one run directory (``--metrics-dir``)."""
    return Run(label=label, seed=seed_from_params(params, params_path), metrics=dict(metrics),
               paths=dict(paths), rev=None, timestamp=timestamp)


# ---------------------------------------------------------------------------------------------
# dvc exp show --json


def _parse_timestamp(value: Any) -> datetime | None:
    if not isinstance(value, str):
        return None
    try:
        stamp = datetime.fromisoformat(value)
    except ValueError:
        return None
    # DVC writes naive local times; drop any zone so all stamps compare.
    return stamp.astimezone().replace(tzinfo=None) if stamp.tzinfo else stamp


def _metric_entry(metrics: Mapping[str, Any], name: str) -> tuple[str, Any]:
    default = DEFAULT_METRIC_PATHS[name]
    candidates = [key for key in metrics if isinstance(key, str)
                  and key.replace("\\", "/") == default]
    # A DVC project below the Git root names its files relative to its own root: match on the
    # path's tail when the plain name is absent.
    candidates = candidates or [key for key in metrics if isinstance(key, str)
                                and key.replace("\\", "/").endswith("/" + default)]
    if not candidates:
        return default, None
    key = candidates[0]
    entry = metrics[key]
    data = entry.get("data") if isinstance(entry, Mapping) else None
    return key, data


def _state_to_run(state: Any, label: str, notes: list[str]) -> Run | None:
    if not isinstance(state, Mapping):
        notes.append(f"skipped {label}: not an experiment state object")
        return None
    error = state.get("error")
    if error:
        message = error.get("msg") if isinstance(error, Mapping) else error
        notes.append(f"skipped {label}: dvc could not collect it ({message})")
        return None
    data = state.get("data")
    if not isinstance(data, Mapping):
        notes.append(f"skipped {label}: no data")
        return None
    params_entry = (data.get("params") or {}).get("params.yaml")
    params = params_entry.get("data") if isinstance(params_entry, Mapping) else None
    try:
        seed = seed_from_params(params, f"params.yaml of {label}")
    except ClaimInputError as exc:
        notes.append(f"skipped {exc}")
        return None
    metrics_all = data.get("metrics") or {}
    metrics, paths = {}, {}
    for name in CLAIM_FILES:
        paths[name], metrics[name] = _metric_entry(metrics_all, name)
    rev = str(state.get("rev"))
    return Run(label=label, seed=seed, metrics=metrics, paths=paths, rev=rev,
               timestamp=_parse_timestamp(data.get("timestamp")))


def runs_from_exp_show(document: Any, *, source: str = "dvc exp show --json output"
                       ) -> tuple[list[Run], list[str]]:
    """Every workspace, commit and finished experiment of a ``dvc exp show --json`` document.

    Entries without ``params.yaml`` ``base.seed``, with a collection error, or still queued,
    running or failed are skipped with a note. The runs' metrics are as DVC shows them, i.e.
    without list-valued keys; see :meth:`Run.with_metrics`.

    Returns
    -------
    runs, notes
        Runs in document order, and one note per skipped entry.

    Raises
    ------
    ClaimInputError
        ``document`` is not a list of commit states (names ``source``).
    """
    if not isinstance(document, list):
        raise ClaimInputError("not a dvc exp show --json document (expected a list of commits, "
                              f"got {type(document).__name__})", path=source)
    runs: list[Run] = []
    notes: list[str] = []
    for index, commit in enumerate(document):
        if not isinstance(commit, Mapping) or not isinstance(commit.get("rev"), str):
            raise ClaimInputError(f"entry {index} is not a commit state with a 'rev'",
                                  path=source)
        rev = commit["rev"]
        label = "workspace" if rev == "workspace" else f"commit {commit.get('name') or rev[:7]}"
        run = _state_to_run(commit, label, notes)
        if run is not None:
            runs.append(run)
        for exp_range in commit.get("experiments") or []:
            if not isinstance(exp_range, Mapping):
                continue
            revs = exp_range.get("revs") or []
            head = revs[0] if revs else None
            head_rev = head.get("rev", "?") if isinstance(head, Mapping) else "?"
            name = exp_range.get("name") or (head.get("name") if isinstance(head, Mapping)
                                             else None) or str(head_rev)[:7]
            exp_label = f"experiment {name!r} (rev {str(head_rev)[:7]})"
            executor = exp_range.get("executor")
            state = executor.get("state") if isinstance(executor, Mapping) else None
            if state in _UNFINISHED_STATES:
                notes.append(f"skipped {exp_label}: {state}")
                continue
            if head is None:
                continue
            run = _state_to_run(head, exp_label, notes)
            if run is not None:
                runs.append(run)
    return runs, notes


# ---------------------------------------------------------------------------------------------
# Selecting runs


def _rank(run: Run) -> datetime:
    return run.timestamp or datetime.min


def select_runs(runs: Iterable[Run], *, strict: bool = False,
                notes: Iterable[str] = ()) -> Selection:
    """The complete runs, the newest one per seed, in seed order.

    Parameters
    ----------
    runs
        Candidate runs.
    strict
        Raise on the first incomplete run (explicitly given files) instead of skipping it
        with a note (a DVC listing holds old commits and half-finished experiments).
    notes
        Earlier notes to carry along.

    Raises
    ------
    ClaimInputError
        No run given, no complete run (the message names the first problem), or ``strict``
        and a run is incomplete.
    """
    notes = list(notes)
    runs = list(runs)
    if not runs:
        raise ClaimInputError("no runs found with a base.seed parameter"
                              + (f" ({notes[0]})" if notes else ""))
    complete: dict[int, list[tuple[Run, RunInputs]]] = {}
    problems: list[str] = []
    for run in runs:
        try:
            inputs = extract_inputs(run)
        except ClaimInputError as exc:
            if strict:
                raise
            problems.append(str(exc))
            notes.append(f"skipped (incomplete) {exc}")
            continue
        complete.setdefault(run.seed, []).append((run, inputs))
    if not complete:
        raise ClaimInputError(f"no complete run among {len(runs)}: {problems[0]}")
    chosen_runs, chosen_inputs = [], []
    for seed in sorted(complete):
        candidates = complete[seed]
        # max() keeps the first of equal stamps: document order decides ties.
        run, inputs = max(candidates, key=lambda pair: _rank(pair[0]))
        if len(candidates) > 1:
            names = ", ".join(c.label for c, _ in candidates)
            notes.append(f"seed {seed}: {len(candidates)} runs ({names}); kept the newest, "
                         f"{run.label}")
        chosen_runs.append(run)
        chosen_inputs.append(inputs)
    return Selection(runs=chosen_runs, inputs=chosen_inputs, notes=notes)


# ---------------------------------------------------------------------------------------------
# Statistics


def t_interval(values: Sequence[float | None], level: float = LEVEL
               ) -> tuple[float | None, float | None, float | None]:
    """``(mean, low, high)``: mean ± t((1 + level) / 2, n - 1) · sd / √n over the non-null values.

    The interval is ``None`` with fewer than two values (no spread to estimate); the mean is
    ``None`` with none.
    """
    x = np.array([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    if len(x) == 0:
        return None, None, None
    mean = float(x.mean())
    if len(x) < 2:
        return mean, None, None
    half = float(scipy.stats.t.ppf((1 + level) / 2, len(x) - 1) * x.std(ddof=1)
                 / math.sqrt(len(x)))
    return mean, mean - half, mean + half


def verdict(low: float | None, high: float | None, expected: str) -> str:
    """``holds`` when the interval lies on the ``expected`` side of 0, ``contradicted`` when on
    the other, else ``not shown`` (also without an interval)."""
    if low is None or high is None:
        return NOT_SHOWN
    if expected == POSITIVE:
        return HOLDS if low > 0 else CONTRADICTED if high < 0 else NOT_SHOWN
    if expected == NEGATIVE:
        return HOLDS if high < 0 else CONTRADICTED if low > 0 else NOT_SHOWN
    raise ValueError(f"expected must be {POSITIVE!r} or {NEGATIVE!r}, not {expected!r}")


def spearman_ttlc(ttlc_s: Sequence[float | None], mean: Sequence[float | None]) -> float | None:
    """Spearman correlation of TTLC and the mean LC probability over the non-empty bins.

    ``None`` when fewer than three bins are filled or either column is constant (undefined).
    """
    pairs = [(t, m) for t, m in zip(ttlc_s, mean, strict=True) if t is not None and m is not None]
    if len(pairs) < 3:
        return None
    t, m = np.array(pairs, dtype=float).T
    if np.ptp(t) == 0 or np.ptp(m) == 0:
        return None
    return float(scipy.stats.spearmanr(t, m)[0])


# ---------------------------------------------------------------------------------------------
# The claims


@dataclass(frozen=True)
class ClaimSpec:
    """One (sub-)claim: how a run's value is computed and what the paper says."""

    key: str
    title: str
    value: Callable[[RunInputs], float | None]
    expected: str
    unit: str
    source: str
    paper: float | None
    paper_note: str
    explanation: str


def _paper_accuracy(k: int) -> float:
    return paper.ADOPTED_BY_MEMBERS[k]["accuracy"]


def _paper_static_gain(direction: str) -> float:
    table = paper.GENERALIZATION[direction]
    return round(table["AE-SVM5*"]["accuracy"] - table["AE-SVM5"]["accuracy"], 6)


def _lc_recall_gain(x: RunInputs) -> float:
    return float(np.mean([x.mcbe5_recall[c] - x.no_balancing_recall[c] for c in LC_CLASSES]))


CLAIMS: tuple[ClaimSpec, ...] = (
    ClaimSpec(
        key="a_mcbe5_vs_1_accuracy",
        title="(a) MCBE β = 5 beats β = 1: accuracy",
        value=lambda x: x.accuracy_k5 - x.accuracy_k1,
        expected=POSITIVE, unit="accuracy",
        source="metrics/evaluate.json by_members (evaluate stage, the trained MCBE): multiclass "
               "accuracy of the first 5 members minus that of the first member",
        paper=round(_paper_accuracy(5) - _paper_accuracy(1), 6),
        paper_note=f"accuracy {_paper_accuracy(1):.3f} → {_paper_accuracy(5):.3f} "
                   "(AE-SVM → AE-SVM5, both highways; the adopted accuracy is the multiclass "
                   "accuracy)",
        explanation="Soft-voting five balanced base learners should classify more windows "
                    "correctly than one."),
    ClaimSpec(
        key="a_mcbe5_vs_1_lk_precision",
        title="(a) MCBE β = 5 beats β = 1: LK precision",
        value=lambda x: x.lk_precision_k5 - x.lk_precision_k1,
        expected=POSITIVE, unit="precision",
        source="metrics/evaluate.json by_members (evaluate stage): multiclass LK precision of "
               "the first 5 members minus that of the first member",
        paper=None,
        paper_note="not given: the paper reports no per-class precision by ensemble size "
                   "(only the adopted precision, 0.904 → 0.912)",
        explanation="Each member sees a different share of the plentiful LK windows, so the "
                    "ensemble should confuse fewer lane changes with lane keeping."),
    ClaimSpec(
        key="a_mcbe20_vs_5_accuracy",
        title="(a) MCBE β = 20 vs β = 5: accuracy",
        value=lambda x: x.mcbe20_accuracy - x.mcbe5_accuracy,
        expected=POSITIVE, unit="accuracy",
        source="metrics/imbalance.json methods (baselines stage, the comparators' own "
               "autoencoder, not the evaluate stage's models): 'MCBE (20)' minus 'MCBE (5)' "
               "multiclass accuracy",
        paper=round(_paper_accuracy(20) - _paper_accuracy(5), 6),
        paper_note=f"accuracy {_paper_accuracy(5):.3f} → {_paper_accuracy(20):.3f} "
                   "(AE-SVM5 → AE-SVM20): the paper's gains flatten after 5 learners",
        explanation="More members beyond five add little in the paper (+0.001); "
                    "'not shown' is the expected outcome at this scale."),
    ClaimSpec(
        key="b_balancing_lc_recall_gain",
        title="(b) without balancing, LC recall collapses",
        value=_lc_recall_gain,
        expected=POSITIVE, unit="recall",
        source="metrics/imbalance.json methods: 'MCBE (5)' minus 'no balancing' multiclass "
               "recall, averaged over LCL and LCR",
        paper=None,
        paper_note="no MCBE − unbalanced figure in the paper; for reference, the unbalanced "
                   f"CS-LSTM recall is LCL {CS_LSTM_RECALL['LCL']:.3f}, LCR "
                   f"{CS_LSTM_RECALL['LCR']:.3f} (see 'reference')",
        explanation="A classifier trained on the imbalanced set favours LK; balancing should "
                    "recover the lane-change recall."),
    *(ClaimSpec(
        key=f"c_static_{direction}",
        title=f"(c) static features help generalization: {direction.replace('_', ' ')}",
        value=lambda x, d=direction: (x.generalize_accuracy[d]["AE-SVM5*"]
                                      - x.generalize_accuracy[d]["AE-SVM5"]),
        expected=POSITIVE, unit="accuracy",
        source=f"metrics/generalize.json {direction}: 'AE-SVM5*' minus 'AE-SVM5' accuracy",
        paper=_paper_static_gain(direction),
        paper_note=f"accuracy {paper.GENERALIZATION[direction]['AE-SVM5']['accuracy']:.3f} → "
                   f"{paper.GENERALIZATION[direction]['AE-SVM5*']['accuracy']:.3f} "
                   "(AE-SVM5 → AE-SVM5★)",
        explanation="The claim needs only one direction: see the combined verdict below.")
      for direction in DIRECTIONS),
    ClaimSpec(
        key="d_lc_probability_vs_ttlc_spearman",
        title="(d) mean LC probability rises as TTLC → 0",
        value=lambda x: spearman_ttlc(x.detection_ttlc_s, x.detection_mean),
        expected=NEGATIVE, unit="correlation",
        source="metrics/evaluate.json detection.ensemble: Spearman correlation of ttlc_s and "
               "mean (the ensemble's mean probability of the true LC class), empty bins skipped",
        paper=None,
        paper_note="shown as a figure only (mean ± std vs TTLC)",
        explanation="The closer the crossing, the more confident the ensemble should be: "
                    "a negative rank correlation with TTLC."),
    ClaimSpec(
        key="d_ensemble_detection_gain_s",
        title="(d) the ensemble detects earlier than one member",
        value=lambda x: x.ensemble_earliest_s - x.member_earliest_s,
        expected=POSITIVE, unit="s",
        source="metrics/evaluate.json detection: ensemble minus member earliest_detection_s "
               "(largest TTLC from which the mean LC probability stays ≥ 0.5)",
        paper=paper.ENSEMBLE_DETECTION_GAIN_S,
        paper_note=f"about +{paper.ENSEMBLE_DETECTION_GAIN_S:.1f} s with 20 members",
        explanation="Positive = the ensemble is confident at a larger TTLC, i.e. earlier. "
                    "The TTLC bins are 0.1 s wide and the detection time is capped at the "
                    "horizon (when both reach it the difference is 0); the ensemble here has "
                    "evaluate's n_members (see 'reference'), not necessarily the paper's 20."),
)

COMBINED_C = "c_static_features_either_direction"


def _stats(values: Sequence[float | None]) -> dict[str, Any]:
    mean, low, high = t_interval(values)
    return {"values": list(values), "mean": mean, "ci_low": low, "ci_high": high}


def _claim_entry(spec: ClaimSpec, seeds: list[int], inputs: list[RunInputs]) -> dict[str, Any]:
    values = [spec.value(x) for x in inputs]
    entry: dict[str, Any] = {
        "title": spec.title, "seeds": seeds, **_stats(values),
        "expected": spec.expected, "unit": spec.unit, "source": spec.source,
        "paper": spec.paper, "paper_note": spec.paper_note, "level": LEVEL,
    }
    entry["verdict"] = verdict(entry["ci_low"], entry["ci_high"], spec.expected)
    missing = [s for s, v in zip(seeds, values, strict=True) if v is None]
    used = len(values) - len(missing)
    notes = []
    if missing:
        notes.append(f"undefined for seed(s) {', '.join(map(str, missing))} "
                     "(fewer than 3 non-empty bins or a constant curve)")
    if used == 1:
        notes.append("one seed: no interval, so not shown")
    elif used == 0:
        notes.append("no value for any seed")
    entry["note"] = "; ".join(notes) or None
    return entry


def compute_claims(selection: Selection) -> dict[str, Any]:
    """The ``metrics/claims.json`` document: one entry per (sub-)claim plus ``n_seeds``.

    Each entry holds ``values`` (seed order), ``seeds``, ``mean``, ``ci_low``, ``ci_high``
    (``None`` with one seed), ``verdict``, ``expected`` (``"> 0"`` / ``"< 0"``), ``source``,
    ``paper`` (the paper's figure for the same quantity, or ``None``) and ``paper_note``.
    Top level also holds ``seeds``, ``runs`` (which run gave each seed), ``notes`` and
    ``combined`` (claim (c)'s verdict over both directions).
    """
    seeds = selection.seeds
    inputs = selection.inputs
    document: dict[str, Any] = {"n_seeds": len(seeds), "seeds": seeds, "level": LEVEL,
                                "runs": [run.label for run in selection.runs],
                                "notes": list(selection.notes)}
    for spec in CLAIMS:
        document[spec.key] = _claim_entry(spec, seeds, inputs)
    document["b_balancing_lc_recall_gain"]["reference"] = {
        "no_balancing_recall": {c: _stats([x.no_balancing_recall[c] for x in inputs])
                                for c in LC_CLASSES},
        "mcbe5_recall": {c: _stats([x.mcbe5_recall[c] for x in inputs]) for c in LC_CLASSES},
        "paper_cs_lstm_recall": {c: CS_LSTM_RECALL[c] for c in LC_CLASSES},
    }
    document["d_ensemble_detection_gain_s"]["reference"] = {
        "n_members": [x.n_members for x in inputs]}
    directions = [document[f"c_static_{d}"]["verdict"] for d in DIRECTIONS]
    combined = (HOLDS if HOLDS in directions
                else CONTRADICTED if all(v == CONTRADICTED for v in directions) else NOT_SHOWN)
    document["combined"] = {COMBINED_C: {
        "verdict": combined, "from": [f"c_static_{d}" for d in DIRECTIONS],
        "rule": "holds if either direction holds; contradicted if both are contradicted",
    }}
    return document


# ---------------------------------------------------------------------------------------------
# Markdown


def _fmt(value: float | None, unit: str) -> str:
    if value is None:
        return "–"
    if unit == "s":
        return f"{value:+.2f} s"
    if unit == "correlation":
        return f"{value:+.2f}"
    return f"{value:+.3f}"


def render_markdown(document: Mapping[str, Any]) -> str:
    """``metrics/claims.md``: the claims table of a :func:`compute_claims` document."""
    seeds = document["seeds"]
    level = round(100 * document.get("level", LEVEL))
    lines = [
        "# The paper's claims across seeds", "",
        f"Seeds: {', '.join(map(str, seeds))} (n = {document['n_seeds']}); runs: "
        f"{', '.join(document.get('runs', []))}.", "",
        f"Each value is one seed's difference (or correlation); the interval is the {level} % "
        "t interval of the mean across seeds. **holds**: the interval lies on the claimed side "
        "of 0; **contradicted**: on the other side; **not shown**: it contains 0 (or one seed).",
        "",
        f"| claim | expected | per-seed values | mean | {level} % CI | verdict | paper |",
        "|---|---|---|---|---|---|---|",
    ]
    specs = [spec for spec in CLAIMS if spec.key in document]
    for spec in specs:
        entry = document[spec.key]
        unit = entry["unit"]
        values = ", ".join(_fmt(v, unit) for v in entry["values"])
        ci = ("–" if entry["ci_low"] is None
              else f"[{_fmt(entry['ci_low'], unit)}, {_fmt(entry['ci_high'], unit)}]")
        lines.append(f"| {entry['title']} | {entry['expected']} | {values} | "
                     f"{_fmt(entry['mean'], unit)} | {ci} | {entry['verdict']} | "
                     f"{_fmt(entry['paper'], unit)} |")
    for combined in document.get("combined", {}).values():
        lines.append(f"| (c) static features help in at least one direction | – | – | – | – | "
                     f"{combined['verdict']} | – |")
    lines += ["", "## What each claim measures", ""]
    for spec in specs:
        entry = document[spec.key]
        text = f"- **{entry['title']}** — {spec.explanation} Source: {entry['source']}. " \
               f"Paper: {entry['paper_note']}."
        if entry.get("note"):
            text += f" Note: {entry['note']}."
        lines.append(text)
    reference = document.get("b_balancing_lc_recall_gain", {}).get("reference")
    if reference:
        parts = []
        for c in LC_CLASSES:
            stats = reference["no_balancing_recall"][c]
            mean = "–" if stats["mean"] is None else f"{stats['mean']:.3f}"
            parts.append(f"{c} {mean} (CS-LSTM in the paper: "
                         f"{reference['paper_cs_lstm_recall'][c]:.3f})")
        lines.append("- Recall without balancing, mean across seeds: " + "; ".join(parts) + ".")
    for combined in document.get("combined", {}).values():
        lines.append(f"- **(c) combined**: {combined['rule']} → {combined['verdict']}.")
    if document.get("notes"):
        lines += ["", "## Notes", ""]
        lines += [f"- {note}" for note in document["notes"]]
    return "\n".join(lines) + "\n"
