"""The whole DVC pipeline on a tiny simulated configuration, as a user runs it.

``dvc repro`` from a fresh repository, a second ``dvc repro`` that does nothing, and
``dvc exp run -S mcbe.n_estimators=3`` followed by ``dvc metrics diff`` showing the change;
what ``dvc metrics show`` and ``dvc plots show`` list of it (docs/dvc-views.md).
"""

from __future__ import annotations

import json
import os
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from laneintent.config.access import RECORD_ENV
from laneintent.headline import count_values

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.slow

TINY = {
    "download": {"sim": {"duration_s": 50.0, "warmup_s": 40.0}},
    "train_ae": {"training": {"epochs": 2}, "max_windows": 1500},
    "mcbe": {"n_estimators": 2},
    "evaluate": {"bootstrap_resamples": 50},
    "generalize": {"n_estimators": 2},
    "baselines": {"training": {"epochs": 2}, "encoder_training": {"epochs": 1},
                  "imbalance": {"encoder_windows": 500}},
    "live": {"duration_s": 10.0, "bootstrap_resamples": 50},
    "operating": {"vehicle_share": 1.0, "bootstrap_resamples": 50},
}


def _merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for key, value in override.items():
        out[key] = _merge(base[key], value) if isinstance(value, dict) else value
    return out


def _run(args: list[str], cwd: Path, *, check: bool = True,
         extra_env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, **(extra_env or {})}
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}"
    env.setdefault("GIT_AUTHOR_NAME", "test")
    env.setdefault("GIT_AUTHOR_EMAIL", "test@example.com")
    env.setdefault("GIT_COMMITTER_NAME", "test")
    env.setdefault("GIT_COMMITTER_EMAIL", "test@example.com")
    result = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True)
    if check:
        assert result.returncode == 0, (f"{' '.join(args)} failed:\n{result.stdout}\n"
                                        f"{result.stderr}")
    return result


def copy_project(path: Path) -> None:
    """Copy the pipeline's files (dvc.yaml, stages/, src/) into ``path``, as a clone has them."""
    for name in ("dvc.yaml", "requirements.lock", "stages", "src"):
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, path / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        else:
            shutil.copy(source, path / name)


PARAMS_READ = ".params-read"
FIRST_RUN = ".first-run-metrics"
"""In the tiny repository: the keys each stage read, and the metrics as the first run wrote."""
def copy_plot_templates(path: Path) -> None:
    """Copy the DVC plot templates (``.dvc/plots/``) into the ``.dvc`` of ``dvc init``."""
    shutil.copytree(ROOT / ".dvc" / "plots", path / ".dvc" / "plots")


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("pipeline")
    copy_project(path)
    params = yaml.safe_load((ROOT / "params.yaml").read_text())
    (path / "params.yaml").write_text(yaml.safe_dump(_merge(params, TINY), sort_keys=False))
    (path / ".gitignore").write_text(f"/data\n/models\n/{PARAMS_READ}\n/{FIRST_RUN}\n")
    _run(["git", "init", "-q"], path)
    _run([sys.executable, "-m", "dvc", "init", "-q"], path)
    copy_plot_templates(path)
    _run(["git", "add", "-A"], path)
    _run(["git", "commit", "-qm", "fresh clone"], path)
    # Every stage records the params keys it reads (laneintent.config.access).
    _run([sys.executable, "-m", "dvc", "repro"], path,
         extra_env={RECORD_ENV: str(path / PARAMS_READ)})
    shutil.copytree(path / "metrics", path / FIRST_RUN)
    _run(["git", "add", "-A"], path)
    _run(["git", "commit", "-qm", "tiny pipeline"], path)
    return path


def test_repro_produces_every_metric_and_says_the_data_is_simulated(repo: Path) -> None:
    evaluate = json.loads((repo / "metrics/details/evaluate.json").read_text())
    assert evaluate["n_members"] == 2
    assert [row["n_members"] for row in evaluate["by_members"]] == [1, 2]
    assert 0.0 < evaluate["multiclass"]["accuracy"] <= 1.0
    download = json.loads((repo / "metrics/details/download.json").read_text())
    assert download["source"] == "sim"
    assert set(download["sites"]) == {"us101", "i80"}
    generalize = json.loads((repo / "metrics/details/generalize.json").read_text())
    assert {"AE-SVM", "AE-SVM2", "AE-SVM*", "AE-SVM2*"} <= set(generalize["us101_to_i80"])
    assert evaluate["events"]["n_events"] > 0
    transfer = json.loads((repo / "metrics/details/transfer.json").read_text())
    # The real sample, whatever the tiny models make of it: 50 LCL / 97 LCR windows, all LK kept.
    assert transfer["clean"]["class_counts"]["LCL"] == 50
    assert transfer["clean"]["class_counts"]["LCR"] == 97
    assert transfer["clean"]["events"]["n_events"] == 13
    assert 0.0 <= transfer["summary"]["real"]["balanced_accuracy"] <= 1.0
    fidelity = json.loads((repo / "metrics/details/fidelity.json").read_text())
    assert fidelity["measures"]["lk_abs_v_y"]["n_real"] == transfer["clean"]["class_counts"]["LK"]
    # The lateral profile holds every real lane change (20 left, 15 right) and the tiny
    # scene's simulated US-101 ones (download's count).
    profile = fidelity["lane_change_profile"]
    assert (profile["left"]["n_events_real"], profile["right"]["n_events_real"]) == (20, 15)
    us101 = download["sites"]["us101"]["total"]
    assert profile["both"]["n_events_simulated"] == (us101["lane_changes_left"]
                                                     + us101["lane_changes_right"])
    # How often changes happen: the sample's 35 in its (16,443 - 45 ramp rows) x 0.1 s, and
    # the tiny scene's whole section, where all of download's US-101 changes lie.
    whole = fidelity["lane_change_moves"]["whole_section"]["events_per_vehicle_hour"]["all"]
    assert whole["real"]["events"] == 35
    assert whole["real"]["rate"] == pytest.approx(35 / ((16443 - 45) * 0.1 / 3600), abs=1e-3)
    assert whole["simulated"]["events"] == profile["both"]["n_events_simulated"]
    # Every vehicle's frames of the sample with a v_y on a counted lane: its 16,443 rows less
    # each of the 288 tracks' first row and the ramp rows; 998 of them within 2 s of a change.
    # The sample's 288 vehicles over those rows: 5.7 s each.
    assert fidelity["lane_changes_per_vehicle"]["real_observed_s_per_vehicle"] == round(
        (16443 - 45) * 0.1 / 288, 1)
    lateral = fidelity["vehicle_lateral"]["measures"]
    assert lateral["abs_v_y_near_changes"]["n_real"] == 998
    assert lateral["abs_v_y_away_from_changes"]["n_real"] + 998 == 16111
    assert fidelity["vehicle_lateral"]["time_share_near_changes"]["real"] == round(998 / 16111, 4)
    # The sample's lateral velocity forgets itself within ~0.3 s (281 vehicles with pairs).
    correlation = fidelity["vehicle_lateral"]["v_y_autocorrelation_away"]
    assert correlation["real"] == [0.6392, 0.4308, 0.2205, 0.1707, -0.02]
    assert correlation["n_vehicles"]["real"] == 281
    assert all(low <= r <= high for low, r, high in zip(
        correlation["real_ci_low"], correlation["real"], correlation["real_ci_high"],
        strict=True))
    # The sample's lateral track jumps (>= 0.5 m/s against the 0.8 s before) twice as often
    # near a change as away from one, beyond both intervals; 13,864 of its frames
    # have the 8 frames before them.
    # In the 4 s before a crossing its jumps go toward the new lane four times as often as
    # back (a step of the change, not symmetric tracking error), beyond both intervals.
    jump = fidelity["vehicle_lateral"]["jump_share"]
    assert jump["real"] == {"away": 0.1199, "near": 0.2801, "before_change_toward": 0.2105,
                            "before_change_against": 0.0542}
    assert jump["real_ci_low"]["near"] > jump["real_ci_high"]["away"]
    assert jump["real_ci_low"]["before_change_toward"] > jump["real_ci_high"][
        "before_change_against"]
    assert (lateral["abs_jump_away_from_changes"]["n_real"],
            lateral["abs_jump_near_changes"]["n_real"]) == (12968, 896)
    # The neighbours of the sample's 242 LK windows, by lane.
    assert {name: m["n_real"] for name, m in fidelity["neighbour_lateral"].items()} == {
        "own_lane_abs_dvy_lk": 382, "left_lane_abs_dvy_lk": 485, "right_lane_abs_dvy_lk": 487}
    # Smoothing the heavy noise's input takes most of the jitter's lateral "velocity" away
    # again; raw NGSIM's level (the fitted noise) leaves the sample's lane keepers as they are.
    noise = fidelity["added_noise_lk_abs_v_y"]
    assert noise["real_heavy"]["p50"] > noise["real_heavy_smoothed"]["p50"] > (
        noise["real"]["p50"])
    assert noise["real_noisy"]["p50"] == pytest.approx(noise["real"]["p50"], rel=0.1)
    assert transfer["noisy_smoothed"]["class_counts"] == transfer["noisy"]["class_counts"]
    assert transfer["heavy_smoothed"]["class_counts"] == transfer["heavy"]["class_counts"]
    assert transfer["lateral_noise"]["raw_ngsim_rows"]["abs_v_y"]["p50"] == pytest.approx(
        0.107, abs=0.001)
    assert transfer["input_smoothing"] == {"method": "savgol", "window": 11, "order": 2}
    report = (repo / "metrics/report.md").read_text()
    assert "The data is simulated" in report
    assert "Real-road transfer" in report and "Simulation fidelity" in report
    for png in ("metrics_vs_members", "lc_probability_vs_ttlc", "confusion", "reliability",
                "transfer_lc_probability_vs_ttlc", "fidelity", "fidelity_profile",
                "live_lead_time"):
        assert (repo / "metrics/plots" / f"{png}.png").stat().st_size > 1000
    live = json.loads((repo / "metrics/details/live.json").read_text())
    assert live["steps"] == 100 and live["site"] == "us101"
    assert live["windows_scored"] > 0 and "latency" not in live
    # The clocks live outside every tracked output: dvc.lock does not change with them.
    clocks = json.loads((repo / "data/timings/live.json").read_text())
    assert clocks["latency"]["threads"] == 1 and clocks["latency"]["loop"]["p99_ms"] > 0
    assert set(json.loads((repo / "data/timings/download.json").read_text())) == {"us101", "i80"}
    assert "wall_s" in json.loads((repo / "data/timings/baselines.json").read_text())[
        "baselines"]
    assert live["events"]["lane_changes_seen"] >= live["events"]["lane_changes_scored"]
    lines = (repo / "metrics/plots/live_lead_time.csv").read_text().splitlines()
    assert lines[0] == "lead_s,crossings" and len(lines) == 17


def test_second_repro_does_nothing(repo: Path) -> None:
    result = _run([sys.executable, "-m", "dvc", "repro"], repo)
    assert "Running stage" not in result.stdout + result.stderr
    status = _run([sys.executable, "-m", "dvc", "status"], repo)
    assert "up to date" in status.stdout


def test_experiment_changes_evaluate_metrics(repo: Path) -> None:
    _run([sys.executable, "-m", "dvc", "exp", "run", "-S", "mcbe.n_estimators=3"], repo)
    diff = _run([sys.executable, "-m", "dvc", "metrics", "diff", "--json"], repo)
    changes = json.loads(diff.stdout)
    evaluate = changes["metrics/evaluate.json"]
    assert evaluate["n_members"] == {"old": 2, "new": 3, "diff": 1}
    # stages upstream of the ensemble were not rerun
    assert "metrics/download.json" not in changes
    # Only headline figures, none of them a clock: a diff a person reads.
    rows = [(name, key) for name, keys in changes.items() for key in keys]
    assert all(name in DECLARED_METRICS for name, _ in rows), rows
    assert not [key for _, key in rows if any(word in key for word in CLOCK_WORDS)]
    assert len(rows) <= 150


def test_the_documented_exp_show_view_fits_a_terminal(repo: Path) -> None:
    # docs/dvc-views.md gives one `dvc exp show --drop ... --keep ...` line as the readable
    # view: run it as written (after the experiment above) and check what it promises.
    doc = (ROOT / "docs" / "dvc-views.md").read_text()
    line = next(line for line in doc.splitlines() if line.startswith("dvc exp show --drop"))
    args = shlex.split(line)
    csv_rows = _run([sys.executable, "-m", "dvc", *args[1:], "--csv"], repo).stdout
    header = csv_rows.splitlines()[0].split(",")
    assert header == ["Experiment", "multiclass.accuracy", "summary.real.balanced_accuracy",
                      "summary.real.lcr_recall", "base.seed", "mcbe.n_estimators",
                      "mcbe.encoder_placement"]
    assert len(csv_rows.splitlines()) >= 3  # workspace, the commit and the experiment
    table = _run([sys.executable, "-m", "dvc", *args[1:], "--no-pager"], repo,
                 extra_env={"COLUMNS": "1000"}).stdout
    assert max(len(line.rstrip()) for line in table.splitlines()) <= 200


def test_claims_reach_experiments_of_earlier_commits(repo: Path) -> None:
    # The claims need 5-member ensembles, which only this experiment has; after the commit
    # DVC lists it under HEAD~1, so by default the claims see no complete run.
    _run([sys.executable, "-m", "dvc", "exp", "run", "--temp", "-S", "mcbe.n_estimators=5",
          "-S", "generalize.n_estimators=5"], repo)
    _run(["git", "commit", "-q", "--allow-empty", "-m", "later"], repo)
    claims = [sys.executable, "-c", "from laneintent.cli import app; app()", "claims",
              "--out-json", str(repo / "claims.json"), "--out-md", str(repo / "claims.md")]
    head_only = subprocess.run(claims, cwd=repo, capture_output=True, text=True)
    assert head_only.returncode == 1
    assert "error: no complete run among 2" in head_only.stderr
    assert not (repo / "claims.json").exists()
    _run([*claims, "--commits", "2"], repo)
    document = json.loads((repo / "claims.json").read_text())
    assert document["n_seeds"] == 1 and document["runs"][0].startswith("experiment '")


def _outputs(repo: Path) -> dict[str, bytes]:
    """Every file the pipeline wrote (metrics, models, data), by relative path."""
    return {p.relative_to(repo).as_posix(): p.read_bytes()
            for top in ("metrics", "models", "data") for p in sorted((repo / top).rglob("*"))
            if p.is_file()}


@pytest.mark.parametrize(("assignment", "named"), [
    ("mcbe.n_estimators=0", "mcbe.n_estimators"),
    ("base.sites=[us101,i81]", "base.sites"),
    ("preprocess.horizon_s=-1", "preprocess.horizon_s"),
])
def test_a_rejected_value_leaves_every_output_as_it_was(repo: Path, assignment: str,
                                                        named: str) -> None:
    params = (repo / "params.yaml").read_bytes()
    before = _outputs(repo)
    try:
        result = _run([sys.executable, "-m", "dvc", "exp", "run", "-S", assignment], repo,
                      check=False)
        assert result.returncode != 0
        errors = [line for line in (result.stdout + result.stderr).splitlines()
                  if line.startswith("error: params:")]
        assert len(errors) == 1 and named in errors[0], result.stdout + result.stderr
        after = _outputs(repo)
        assert sorted(after) == sorted(before)
        changed = [name for name in before if before[name] != after[name]]
        assert changed == []
    finally:
        (repo / "params.yaml").write_bytes(params)


# Keys a stage lists but the tiny (simulated, NGSIM-sites) pipeline cannot read, with why.
READ_ONLY_ELSEWHERE = {
    "download.path": "read only with download.source local or highd",
    "download.highd": "read only for the site highd",
    "download.portal.base_url": "read only with download.source ngsim",
    "download.portal.dataset": "read only with download.source ngsim",
    "download.recording": "read only with download.source local (files whose times lost "
                          "precision)",
    "mcbe.per_learner": "read only with mcbe.encoder_placement per_learner (generalize fits "
                        "its own ensembles)",
    "download.sim.i80_bottleneck_speed_m_s": "live reads it only with live.site i80",
    "download.sim.i80_ramp_share": "live reads it only with live.site i80",
}


def _dvc_params(stage: str) -> list[str]:
    spec = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"][stage]
    return [entry for entry in spec.get("params", []) if isinstance(entry, str)]


def _covers(entry: str, key: str) -> bool:
    return key == entry or key.startswith(entry + ".")


def test_each_stage_lists_exactly_the_params_it_reads(repo: Path) -> None:
    from laneintent.config import performance_only_keys
    from laneintent.config.access import keys_read

    performance = performance_only_keys()
    read = keys_read(repo / PARAMS_READ)
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]
    problems = []
    for stage in stages:
        if stage == "validate":  # reads every key: it depends on the whole params.yaml
            assert "params.yaml" in stages[stage]["deps"]
            continue
        listed = _dvc_params(stage)
        keys = {key for key in read.get(stage, set())
                if not any(_covers(p, key) for p in performance)}
        unlisted = sorted(key for key in keys if not any(_covers(e, key) for e in listed))
        unread = sorted(entry for entry in listed
                        if not any(_covers(entry, key) for key in keys)
                        and entry not in READ_ONLY_ELSEWHERE)
        if unlisted:
            problems.append(f"{stage} reads but does not list: {unlisted}")
        if unread:
            problems.append(f"{stage} lists but does not read: {unread}")
    assert problems == []


GOLDEN = ROOT / "tests" / "golden" / "tiny-metrics"
"""The tiny pipeline's metrics as the lock's environment writes them (figures, not PNGs).
``LANEINTENT_UPDATE_GOLDEN=1 pytest tests/test_pipeline.py`` rewrites them from this run."""


def _golden_copy(source: Path, target: Path) -> None:
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("*.png"))


def test_the_tiny_pipeline_reproduces_its_golden_metrics(repo: Path) -> None:
    from laneintent.reproducibility import compare_directories

    first = repo / FIRST_RUN
    if os.environ.get("LANEINTENT_UPDATE_GOLDEN"):
        _golden_copy(first, GOLDEN)
    comparison = compare_directories(GOLDEN, first)
    comparison.extra = [name for name in comparison.extra if not name.endswith(".png")]
    if comparison.identical:
        return
    golden_environment = json.loads((GOLDEN / "environment.json").read_text())
    environment = json.loads((first / "environment.json").read_text())
    if environment != golden_environment:
        pytest.skip("the golden metrics were written in another environment "
                    f"({golden_environment['packages']}, torch "
                    f"{golden_environment['torch_cpu_capability']}); install through "
                    "requirements.lock to compare")
    pytest.fail("the tiny pipeline's metrics moved (rerun with LANEINTENT_UPDATE_GOLDEN=1 "
                "if intended, and say why in the commit):\n" + "\n".join(comparison.lines()))
DECLARED_METRICS = (
    "metrics/download.json", "metrics/preprocess.json", "metrics/baselines.json",
    "metrics/imbalance.json", "metrics/train_ae/metrics.json", "metrics/train_mcbe.json",
    "metrics/evaluate.json", "metrics/generalize.json", "metrics/transfer.json",
    "metrics/fidelity.json", "metrics/live.json", "metrics/operating.json")
"""Every file dvc.yaml declares as a metric: the stages' headlines (and DVCLive's summary)."""

CLOCK_WORDS = ("latency", "seconds", "wall", "timing", "fit_s", "_ms", "elapsed", "clock")
"""Parts of a key that name a wall-clock measurement."""


def _keys(document: object, prefix: str = "") -> list[str]:
    if isinstance(document, dict):
        return [key for name, value in document.items()
                for key in _keys(value, f"{prefix}{name}.")]
    return [prefix.rstrip(".")]


def test_declared_metrics_are_the_headlines_about_a_hundred_values_and_no_clock(
        repo: Path) -> None:
    declared = sorted(path for stage in yaml.safe_load((repo / "dvc.yaml").read_text())[
        "stages"].values() for entry in stage.get("metrics", []) for path in entry)
    assert declared == sorted(DECLARED_METRICS)
    counts = {path: count_values(json.loads((repo / path).read_text())) for path in declared}
    assert all(counts.values()), counts
    assert sum(counts.values()) <= 150, counts
    keys = [f"{path}:{key}" for path in declared
            for key in _keys(json.loads((repo / path).read_text()))]
    assert not [key for key in keys if any(word in key for word in CLOCK_WORDS)]
    # What dvc metrics show lists is exactly these files' values.
    shown = json.loads(_run([sys.executable, "-m", "dvc", "metrics", "show", "--json"],
                            repo).stdout)
    assert sorted(shown[""]["data"]) == sorted(DECLARED_METRICS)
    # (DVC leaves out nulls and lists: at most the files' values.)
    listed = {path: count_values(entry["data"]) for path, entry in shown[""]["data"].items()}
    assert all(0 < listed[path] <= counts[path] for path in declared), (listed, counts)
    # The headline of a file is its details' values at the same keys.
    details = json.loads((repo / "metrics/details/evaluate.json").read_text())
    headline = json.loads((repo / "metrics/evaluate.json").read_text())
    assert headline["multiclass"]["recall"] == details["multiclass"]["recall"]
    assert "by_members" not in headline and "by_members" in details
    live = json.loads((repo / "metrics/live.json").read_text())
    assert "latency" not in live and live["events"]["lane_changes_seen"] >= 0


def _titles(spec: object) -> dict[str, list[str]]:
    """Every ``title`` of an x or y encoding in a Vega-Lite spec, by channel."""
    found: dict[str, list[str]] = {"x": [], "y": []}
    if isinstance(spec, dict):
        encoding = spec.get("encoding")
        if isinstance(encoding, dict):
            for channel in ("x", "y"):
                title = (encoding.get(channel) or {}).get("title")
                if title:
                    found[channel].append(title)
        for value in spec.values():
            inner = _titles(value)
            for channel in found:
                found[channel] += inner[channel]
    elif isinstance(spec, list):
        for value in spec:
            inner = _titles(value)
            for channel in found:
                found[channel] += inner[channel]
    return found


def test_plots_show_each_figure_once_with_labelled_axes(repo: Path) -> None:
    shown = json.loads(_run([sys.executable, "-m", "dvc", "plots", "show", "--json", "-o",
                             str(repo.parent / "plots_out")], repo).stdout)
    assert not shown.get("errors"), shown.get("errors")
    plots = shown["data"]
    vega = {name: entries for name, entries in plots.items()
            if [e["type"] for e in entries] == ["vega"]}
    images = {name for name, entries in plots.items()
              if [e["type"] for e in entries] == ["image"]}
    assert sorted(vega) == sorted([
        "Autoencoder training loss", "Multiclass performance vs number of base learners",
        "Mean predicted lane-change probability vs TTLC",
        "Lane-change probability vs TTLC, simulated test set vs real US-101",
        "Confusion matrix (balanced test set)", "Reliability (balanced test set)",
        "Live loop, lead time of announced lane changes",
        "Operating curve, simulated test stream (tuning and report halves)",
        "Operating curve, real US-101 sample", "Operating curve, live loop",
        "Reliability on the simulated stream, by prior"])
    assert images == {f"metrics/plots/{name}.png" for name in (
        "metrics_vs_members", "lc_probability_vs_ttlc", "confusion", "reliability",
        "transfer_lc_probability_vs_ttlc", "fidelity", "fidelity_profile", "live_lead_time")}
    assert len(plots) == len(vega) + len(images)  # no stage CSV drawn again by default
    for name, (entry,) in vega.items():
        content = entry["content"]
        assert content["title"]["text"] == name
        titles = _titles(content)
        assert titles["x"] and titles["y"], name
        assert not {"x", "y", "step"} & set(titles["x"] + titles["y"]), (name, titles)
        assert content["data"]["values"], name
    # TTLC runs from the horizon down to the crossing, as in the paper.
    for name in ("Mean predicted lane-change probability vs TTLC",
                 "Lane-change probability vs TTLC, simulated test set vs real US-101"):
        assert vega[name][0]["content"]["encoding"]["x"]["scale"] == {"reverse": True}
    confusion = vega["Confusion matrix (balanced test set)"][0]["content"]["spec"]["encoding"]
    assert confusion["x"]["field"] == "predicted" and confusion["y"]["field"] == "actual"
    assert confusion["x"]["sort"] == confusion["y"]["sort"] == ["LCL", "LK", "LCR"]
