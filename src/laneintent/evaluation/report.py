"""``metrics/report.md``: the paper's tables beside ours, with the data source stated plainly."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from laneintent.data.labels import CLASS_NAMES
from laneintent.evaluation import paper


def _f(value: float | None) -> str:
    return "–" if value is None else f"{value:.3f}"


def _d(ours: float | None, theirs: float | None) -> str:
    if ours is None or theirs is None:
        return "–"
    return f"{ours - theirs:+.3f}"


def _data_statement(source: str) -> str:
    if source == "sim":
        return ("**The data is simulated.** These numbers come from SUMO simulations of road "
                "layouts modelled on the two NGSIM sites (written in the NGSIM schema and read "
                "through the same parser), not from the real NGSIM recordings. They test the "
                "pipeline; they do not reproduce the paper's results. Run with "
                "`download.source=ngsim` (see README) for the real comparison.")
    if source == "highd":
        return ("**The data is highD** (German highways, drone video; source `highd`), not the "
                "paper's NGSIM US-101 and I-80: the paper's figures are a reference, not a "
                "like-for-like comparison.")
    return ("**The data is the real NGSIM US-101 and I-80 trajectory data** "
            f"(source `{source}`).")


def _distribution(preprocess: Mapping[str, Any]) -> list[str]:
    lines = ["## Distribution of maneuvers (paper Table \"Distribution of maneuvers\")", "",
             "| site | | LCL | LCR | LK |", "|---|---|---|---|---|"]
    sites = preprocess.get("sites", {})
    # The paper's sites first; ours beyond them (highd) get an "ours" row only.
    for site in [*paper.DISTRIBUTION, *(s for s in sites if s not in paper.DISTRIBUTION)]:
        theirs = paper.DISTRIBUTION.get(site)
        if theirs:
            total = sum(theirs.values())
            cells = [f"{theirs[c]} ({100 * theirs[c] / total:.1f} %)"
                     for c in ("LCL", "LCR", "LK")]
            lines.append(f"| {site} | paper | " + " | ".join(cells) + " |")
        ours = sites.get(site)
        if ours:
            counts = ours["windows"]
            n = max(sum(counts[c] for c in ("LCL", "LCR", "LK")), 1)
            cells = [f"{counts[c]} ({100 * counts[c] / n:.1f} %)" for c in ("LCL", "LCR", "LK")]
            lines.append(f"| {site} | ours | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _adopted(evaluate: Mapping[str, Any]) -> list[str]:
    lines = ["## Performance by adopted metrics (paper Table \"Performance by adopted metrics\")",
             "", "Ours on the balanced test set; Δ = ours − paper.", "",
             "| model | P paper | P ours | Δ | R paper | R ours | Δ | F1 paper | F1 ours | Δ "
             "| Acc paper | Acc ours | Δ |", "|---" * 13 + "|"]
    ours_by_k = {row["n_members"]: row["adopted"] for row in evaluate["by_members"]}
    for k, theirs in paper.ADOPTED_BY_MEMBERS.items():
        ours = ours_by_k.get(k)
        cells = []
        for key in ("precision", "recall", "f1", "accuracy"):
            mine = None if ours is None else ours[key]
            cells += [_f(theirs[key]), _f(mine), _d(mine, theirs[key])]
        name = "AE-SVM" if k == 1 else f"AE-SVM{k}"
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    boot = evaluate.get("bootstrap", {})
    if boot:
        n = evaluate["n_members"]
        acc, f1 = boot["accuracy"], boot["adopted_f1"]
        lines += ["", f"95 % bootstrap intervals (test vehicles resampled) for AE-SVM{n}: "
                  f"accuracy [{acc['low']:.3f}, {acc['high']:.3f}], "
                  f"adopted F1 [{f1['low']:.3f}, {f1['high']:.3f}]."]
    return [*lines, ""]


def _detection(evaluate: Mapping[str, Any]) -> list[str]:
    det = evaluate["detection"]
    member = det["member"]["earliest_detection_s"]
    ensemble = det["ensemble"]["earliest_detection_s"]
    return ["## Lane-change confidence vs TTLC (paper Fig. \"Mean and standard deviation ...\")",
            "", f"Mean probability of the true lane change stays ≥ 0.5 from TTLC "
            f"{member:.1f} s for one random member (#{det['member_index']}) and from "
            f"{ensemble:.1f} s for the {evaluate['n_members']}-member ensemble "
            f"(ensemble earlier by {ensemble - member:+.1f} s; paper: about "
            f"+{paper.ENSEMBLE_DETECTION_GAIN_S:.1f} s with 20 members).", ""]


def _generalization(generalize: Mapping[str, Any]) -> list[str]:
    if "skipped" in generalize:
        return ["## Generalization", "", f"Skipped: {generalize['skipped']}.", ""]
    titles = {"us101_to_i80": "US-101 model on I80 data", "i80_to_us101":
              "I80 model on US-101 data"}
    lines: list[str] = []
    for direction, title in titles.items():
        if direction not in generalize:
            continue
        lines += _generalization_table(f"{title} (paper Table \"{title}\")",
                                       paper.GENERALIZATION[direction], generalize[direction])
    # Other pairs (generalize.pair, e.g. NGSIM <-> highD): ours only.
    for direction, results in generalize.items():
        if direction in titles or not isinstance(results, Mapping):
            continue
        source, _, target = direction.partition("_to_")
        models = {name: None for name in results if name != "test_windows"}
        lines += _generalization_table(f"{source} model on {target} data", models, results)
    return lines


def _generalization_table(title: str, papers: Mapping[str, Any],
                          ours_all: Mapping[str, Any]) -> list[str]:
    lines = [f"## {title}", "",
             "| model | | P LCL | P LK | P LCR | R LCL | R LK | R LCR | Acc |",
             "|---" * 9 + "|"]
    for model, theirs in papers.items():
        for who, values in (("paper", theirs), ("ours", ours_all.get(model))):
            if values is None:
                continue
            cells = [_f(values["precision"][c]) for c in CLASS_NAMES]
            cells += [_f(values["recall"][c]) for c in CLASS_NAMES]
            cells.append(_f(values["accuracy"]))
            lines.append(f"| {model} | {who} | " + " | ".join(cells) + " |")
    lines.append("")
    return lines


def _baselines(baselines: Mapping[str, Any]) -> list[str]:
    lines = ["## Baseline performance by adopted metrics (paper Table \"Baseline performance\")",
             "", "| model | | P | R | F1 | Acc | LK Rec. |", "|---" * 7 + "|"]
    for model, theirs in paper.BASELINES.items():
        for who, values in (("paper", theirs), ("ours", baselines.get("models", {}).get(model))):
            if values is None:
                continue
            cells = [_f(values[k]) for k in ("precision", "recall", "f1", "accuracy",
                                             "lk_recall")]
            lines.append(f"| {model} | {who} | " + " | ".join(cells) + " |")
    return [*lines, ""]


def _imbalance(imbalance: Mapping[str, Any]) -> list[str]:
    lines = ["## Imbalance handling on the same encoder (beyond the paper)", "",
             "| method | R LCL | R LK | R LCR | Acc | Acc 95 % | adopted F1 | F1 95 % "
             "| LK used |", "|---" * 9 + "|"]
    methods = imbalance.get("methods", {})
    # The JSON is key-sorted; "method_order" keeps the table in the comparators' order.
    for method in imbalance.get("method_order", list(methods)):
        v = methods[method]
        r = v["multiclass"]["recall"]
        ci_a, ci_f = v["bootstrap"]["accuracy"], v["bootstrap"]["adopted_f1"]
        used = v.get("training_set", {}).get("lk_share_used")
        lines.append(f"| {method} | {_f(r['LCL'])} | {_f(r['LK'])} | {_f(r['LCR'])} | "
                     f"{_f(v['multiclass']['accuracy'])} | [{ci_a['low']:.3f}, "
                     f"{ci_a['high']:.3f}] | {_f(v['adopted']['f1'])} | "
                     f"[{ci_f['low']:.3f}, {ci_f['high']:.3f}] | "
                     f"{'' if used is None else f'{used:.0%}'} |")
    return [*lines, ""]


def _interval(boot: Mapping[str, Any] | None) -> str:
    return "–" if not boot else f"[{boot['low']:.3f}, {boot['high']:.3f}]"


def _transfer(transfer: Mapping[str, Any], evaluate: Mapping[str, Any] | None) -> list[str]:
    sample = transfer["sample"]
    lines = ["## Real-road transfer (beyond the paper)", "",
             f"The ensemble trained on the default data, scored on the real reference sample "
             f"({sample['rows']} rows, {sample['vehicles']} vehicles of NGSIM "
             f"{sample['site']}; never trained on). Balanced as the test set; 95 % intervals "
             "resample vehicles. *real + noise*: the sample with raw NGSIM's tracking noise "
             "added (`transfer.added_noise`, fitted to raw NGSIM rows); *real + heavy noise*: a "
             "stress test well beyond it (`transfer.heavy_noise`); *input smoothed*: the same "
             "noisy windows built with `transfer.input_smoothing`, the model unchanged.", "",
             "| | windows | balanced acc | 95 % | adopted F1 | 95 % | R LCL | R LK | R LCR "
             "| LK false alarms | flagged at TTLC ≥ 1 s | median lead |", "|---" * 12 + "|"]
    rows: list[tuple[str, Mapping[str, Any]]] = []
    if evaluate is not None:
        rows.append(("simulated test set", {"balanced": evaluate, "events": evaluate.get(
            "events"), "n_windows": evaluate["n_windows"]}))
    rows += [("real sample", transfer["clean"]), ("real + noise", transfer["noisy"])]
    for key, name in (("noisy_smoothed", "real + noise, input smoothed"),
                      ("heavy", "real + heavy noise"),
                      ("heavy_smoothed", "real + heavy noise, input smoothed")):
        if key in transfer:
            rows.append((name, transfer[key]))
    for name, part in rows:
        balanced = part["balanced"]
        recall = balanced["multiclass"]["recall"]
        boot = balanced.get("bootstrap", {})
        alarm = part.get("lk_false_alarm_rate", {}).get("value")
        events = part.get("events") or {}
        flagged = events.get("flagged", {}).get("ttlc_ge_1s")
        lines.append(
            f"| {name} | {part['n_windows']} | {_f(balanced['multiclass']['accuracy'])} | "
            f"{_interval(boot.get('accuracy'))} | {_f(balanced['adopted']['f1'])} | "
            f"{_interval(boot.get('adopted_f1'))} | {_f(recall['LCL'])} | {_f(recall['LK'])} | "
            f"{_f(recall['LCR'])} | {_f(alarm)} | {_f(flagged)} | "
            f"{_f(events.get('median_lead_s'))} s |")
    events = transfer["clean"]["events"]
    observed = events["n_observed_ttlc_ge"]
    lines += ["", f"Real lane-change events: {events['n_events']} with windows "
              f"({', '.join(f'{n} observed at TTLC ≥ {t}' for t, n in observed.items())}); "
              "the median lead among events observed at TTLC ≥ "
              + ", ".join(f"{t}: {_f(v)} s" for t, v in
                          events["median_lead_s_observed_ttlc_ge"].items())
              + _ceiling(events.get("median_observed_s")) + ".", ""]
    return lines + _event_rows(transfer["clean"].get("event_rows"))


def _event_rows(rows: list[Mapping[str, Any]] | None) -> list[str]:
    """The real sample's lane changes one by one (older transfer files lack them)."""
    if not rows:
        return []
    lines = ["The real lane changes one by one (as recorded): TTLC of the first window "
             "(observed), of the first correct one (first flag), the lead, and how the "
             "event's windows were predicted.", "",
             "| event | side | observed | first flag | lead | predicted LCL / LK / LCR |",
             "|---" * 6 + "|"]
    for row in rows:
        predicted = row["predicted"]
        lines.append(f"| {row['event']} | {row['side']} | {row['observed_s']:.1f} s | "
                     f"{row['first_flag_s']:.1f} s | {row['lead_s']:.1f} s | "
                     f"{predicted['LCL']} / {predicted['LK']} / {predicted['LCR']} |")
    return [*lines, ""]


def _ceiling(median_observed_s: float | None) -> str:
    # Older transfer files lack it; the sentence then ends where it did.
    if median_observed_s is None:
        return ""
    return ("; the median observed span, which no predictor's median lead can exceed: "
            f"{_f(median_observed_s)} s")


def _fidelity(fidelity: Mapping[str, Any]) -> list[str]:
    site = fidelity.get("compared_site", "us101")
    title = ("Simulation fidelity" if site == "us101"
             else f"Training data ({site}) against the real US-101 sample")
    lines = [f"## {title}: what the classifier reads (metrics/details/fidelity.json)", "",
             "| measure | n sim | n real | sim p50 | real p50 | sim p90 | real p90 "
             "| Wasserstein-1 | KS |", "|---" * 9 + "|"]
    # Older fidelity files lack the neighbours' rows; the table then ends where it did.
    compared = {**fidelity["measures"], **{f"neighbours: {name}": m for name, m in
                                           fidelity.get("neighbour_lateral", {}).items()}}
    for name, m in compared.items():
        lines.append(f"| {name} | {m['n_simulated']} | {m['n_real']} | "
                     f"{_f(m['simulated']['p50'])} | {_f(m['real']['p50'])} | "
                     f"{_f(m['simulated']['p90'])} | {_f(m['real']['p90'])} | "
                     f"{_f(m['wasserstein'])} | {_f(m['ks'])} |")
    per_vehicle = fidelity.get("lane_changes_per_vehicle", {})
    watched = ""
    if per_vehicle.get("real_observed_s_per_vehicle") is not None:
        simulated_s = per_vehicle.get("simulated_observed_s_per_vehicle")
        watched = (" (each vehicle observed on the counted lanes for "
                   f"{'–' if simulated_s is None else f'{simulated_s:.1f}'} s simulated, "
                   f"{per_vehicle['real_observed_s_per_vehicle']:.1f} s real on average: per "
                   "vehicle the two compare only as far as these agree; the rates per "
                   "vehicle-hour do not depend on it)")
    lines += ["", "Lane changes per vehicle: simulated "
              f"{_f(per_vehicle.get('simulated'))}, real {_f(per_vehicle.get('real'))}"
              f"{watched}.", ""]
    lateral = fidelity.get("vehicle_lateral")
    if lateral:
        lines += _vehicle_lateral(lateral)
    direction = fidelity.get("lane_change_direction")
    if direction:
        lines += ["Left/right lane-change events (left per right):", "",
                  "| site | simulated | real sample | target (paper-derived) |", "|---" * 4 + "|"]
        for site, entry in direction.items():
            cells = [_events_cell(entry.get(side)) for side in ("simulated", "real", "target")]
            lines.append(f"| {site} | " + " | ".join(cells) + " |")
        lines.append("")
    profile = fidelity.get("lane_change_profile")
    if profile:
        lines += _profile(profile)
    moves = fidelity.get("lane_change_moves")
    if moves:
        lines += _moves(moves)
    noisy = fidelity.get("added_noise_lk_abs_v_y")
    if noisy:
        lines += ["Lane keepers' |v_y| (m/s, median / 90th percentile; KS to the simulated "
                  f"training data): simulated {_f(noisy['simulated']['p50'])} / "
                  f"{_f(noisy['simulated']['p90'])}; the real sample as recorded "
                  f"{_f(noisy['real']['p50'])} / {_f(noisy['real']['p90'])} "
                  f"(KS {_f(noisy['real']['ks_to_simulated'])}); with the added noise of "
                  f"`transfer.added_noise` {_f(noisy['real_noisy']['p50'])} / "
                  f"{_f(noisy['real_noisy']['p90'])} "
                  f"(KS {_f(noisy['real_noisy']['ks_to_simulated'])})"
                  + _smoothed_noise(noisy.get("real_noisy_smoothed"))
                  + _heavy_noise(noisy.get("real_heavy"), noisy.get("real_heavy_smoothed"))
                  + ".", ""]
    return lines


def _vehicle_lateral(lateral: Mapping[str, Any]) -> list[str]:
    """Every vehicle's |v_y| away from and near its changes: ``fidelity.vehicle_lateral``."""
    parts = []
    for name, label in (("abs_v_y_away_from_changes", "away from changes"),
                        ("abs_v_y_near_changes", "near one")):
        m = lateral["measures"].get(name)
        if m:
            parts.append(f"{label}: simulated {_f(m['simulated']['p50'])} / "
                         f"{_f(m['simulated']['p90'])}, real {_f(m['real']['p50'])} / "
                         f"{_f(m['real']['p90'])} (KS {_f(m['ks'])})")
    share = lateral["time_share_near_changes"]
    return [f"Every vehicle's |v_y| (m/s, median / 90th percentile) at every frame of the "
            f"sample's stretch, {'; '.join(parts)}. Share of vehicle-time within "
            f"{lateral['near_change_s']:g} s of a change: simulated {_f(share['simulated'])}, "
            f"real {_f(share['real'])}.", "",
            *_autocorrelation(lateral.get("v_y_autocorrelation_away")),
            *_jump_share(lateral.get("jump_share"))]


def _jump_share(entry: Mapping[str, Any] | None) -> list[str]:
    """The share of frames with a large lateral jump, away from and near changes."""
    if not entry:
        return []
    def cell(key: str, label: str) -> str:
        return (f"{label} {_f(entry['simulated'].get(key))} against "
                f"{_f(entry['real'].get(key))} [{_f(entry['real_ci_low'].get(key))}, "
                f"{_f(entry['real_ci_high'].get(key))}]")

    cells = [cell("away", "away from changes"), cell("near", "near one")]
    if "before_change_toward" in entry["real"]:
        cells.append(f"in the {entry['before_change_s']:g} s before a crossing "
                     + cell("before_change_toward", "toward the new lane") + ", "
                     + cell("before_change_against", "toward the old one"))
    return [f"Share of frames whose v_y jumps at least {entry['threshold_m_s']:g} m/s from the "
            f"0.8 s before (what a window's last step shows), simulated against real "
            f"(bootstrap over the real vehicles): {'; '.join(cells)}.", ""]


def _autocorrelation(entry: Mapping[str, Any] | None) -> list[str]:
    """The v_y autocorrelation away from changes per lag, simulated against real."""
    if not entry:
        return []
    level = round(100 * entry["bootstrap_level"])
    cells = [f"{lag:g} s: {_f(sim)} against {_f(real)} [{_f(low)}, {_f(high)}]"
             for lag, sim, real, low, high in zip(
                 entry["lag_s"], entry["simulated"], entry["real"], entry["real_ci_low"],
                 entry["real_ci_high"], strict=True)]
    return [f"Autocorrelation of v_y away from changes, simulated against real ({level} % "
            f"bootstrap over the real vehicles) at a lag of {'; '.join(cells)}: how soon the "
            "lateral velocity forgets itself.", ""]


def _smoothed_noise(entry: Mapping[str, Any] | None) -> str:
    """The noisy lane keepers' |v_y| after `transfer.input_smoothing`, when reported."""
    if not entry:
        return ""
    return (f"; the same with the input smoothed (`transfer.input_smoothing`) "
            f"{_f(entry['p50'])} / {_f(entry['p90'])} (KS {_f(entry['ks_to_simulated'])})")


def _heavy_noise(entry: Mapping[str, Any] | None, smoothed: Mapping[str, Any] | None) -> str:
    """The lane keepers' |v_y| under `transfer.heavy_noise` (and smoothed), when reported."""
    if not entry:
        return ""
    text = (f"; with the heavy noise of `transfer.heavy_noise` {_f(entry['p50'])} / "
            f"{_f(entry['p90'])} (KS {_f(entry['ks_to_simulated'])})")
    if smoothed:
        text += (f", input smoothed {_f(smoothed['p50'])} / {_f(smoothed['p90'])} "
                 f"(KS {_f(smoothed['ks_to_simulated'])})")
    return text


def _profile(profile: Mapping[str, Any]) -> list[str]:
    """The lane-change lateral profile table of ``fidelity.lane_change_profile``."""
    level = round(100 * profile["bootstrap_level"])
    sides = ("both", "left", "right")
    counts = ", ".join(f"{side} {profile[side]['n_events_simulated']} / "
                       f"{profile[side]['n_events_real']}" for side in sides)
    lines = ["Lane changes' median |v_y| (m/s) around the crossing, one value per event from "
             f"its own track (events simulated / real: {counts}); real: median "
             f"[{level} % interval over events]:", "",
             "| time from crossing (s) | " + " | ".join(f"{side} sim | {side} real"
                                                       for side in sides) + " |",
             "|---" * (1 + 2 * len(sides)) + "|"]
    for i, offset in enumerate(profile["offsets_s"]):
        cells = []
        for side in sides:
            entry = profile[side]
            cells += [_f(entry["simulated_median"][i]),
                      f"{_f(entry['real_median'][i])} [{_f(entry['real_ci_low'][i])}, "
                      f"{_f(entry['real_ci_high'][i])}] (n={entry['n_observed_real'][i]})"]
        lines.append(f"| {offset:+.1f} | " + " | ".join(cells) + " |")
    outside = "; ".join(f"{side}: " + (", ".join(f"{o:+.1f}" for o in profile[side]["outside_s"])
                                       or "none") for side in sides)
    lines += ["", f"Simulated median outside the real interval at (s): {outside}.", ""]
    return lines


def _moves(moves: Mapping[str, Any]) -> list[str]:
    """Where the lane changes happen: ``fidelity.lane_change_moves`` as a table."""
    low, high = moves["sample_span_m"]
    span, whole = moves["sample_span"], moves["whole_section"]
    partial = ", ".join(str(lane) for lane in span["partial_lanes"])
    lines = [f"Lane changes by move (from > to lane): simulated where the real sample was "
             f"recorded (local_y {low:.0f}–{high:.0f} m; {span['n_events_simulated']} events) "
             f"and over the whole section ({whole['n_events_simulated']}), against the "
             f"{span['n_events_real']} real ones:", "",
             "| move | simulated, sample span | simulated, whole section | real events |",
             "|---" * 4 + "|"]
    for move in sorted(set(span["simulated_share"]) | set(whole["simulated_share"]),
                       key=lambda m: tuple(int(lane) for lane in m.split(">"))):
        lines.append(f"| {move} | {_f(span['simulated_share'].get(move))} | "
                     f"{_f(whole['simulated_share'].get(move))} | "
                     f"{span['real_events'].get(move, whole['real_events'].get(move, 0))} |")
    share, whole_share = span["partial_lane_share"], whole["partial_lane_share"]
    level = round(100 * share["level"])
    lines += ["", f"Total variation distance of the move shares: {_f(span['total_variation'])} "
              f"(sample span), {_f(whole['total_variation'])} (whole section). Share of changes "
              f"into or out of lane {partial} (runs along part of the section): simulated "
              f"{_f(share['simulated'])} (sample span), {_f(whole_share['simulated'])} "
              f"(whole section); real {_f(share['real'])} [{_f(share['real_ci_low'])}, "
              f"{_f(share['real_ci_high'])}] ({level} % exact binomial).", ""]
    rates = span.get("events_per_vehicle_hour")
    if rates:
        every, outside = rates["all"], rates["outside_partial_lanes"]
        lines += ["How often: lane changes per vehicle-hour observed on the counted lanes of "
                  f"the sample span (simulated {_f(rates['simulated_vehicle_hours'])} h, real "
                  f"{_f(rates['real_vehicle_hours'])} h): simulated "
                  f"{_f(every['simulated']['rate'])}, real {_rate_cell(every['real'])}; "
                  f"outside lane {partial}: simulated {_f(outside['simulated']['rate'])}, real "
                  f"{_rate_cell(outside['real'])} ({level} % exact Poisson).", ""]
    return lines


def _rate_cell(rate: Mapping[str, Any]) -> str:
    return f"{_f(rate['rate'])} [{_f(rate['ci_low'])}, {_f(rate['ci_high'])}]"


def _events_cell(events: Mapping[str, Any] | None) -> str:
    if not events:
        return "–"
    ratio = events["left_per_right"]
    return f"{events['left']} / {events['right']} ({'–' if ratio is None else f'{ratio:.1f}'})"


def _environment(environment: Mapping[str, Any]) -> list[str]:
    """The versions that shaped the numbers (``metrics/environment.json``)."""
    packages = environment.get("packages") or {}
    rows = [("Python", environment.get("python")),
            ("SUMO binary executed", environment.get("sumo_binary_version")),
            ("torch CPU kernels", environment.get("torch_cpu_capability"))]
    rows += [(name, version) for name, version in sorted(packages.items())]
    return (["## Environment", "",
             "Made with (`metrics/environment.json`; `requirements.lock` pins them):", "",
             "| | version |", "|---|---|"]
            + [f"| {name} | {value if value is not None else '–'} |" for name, value in rows]
            + [""])


def build_report(
    *,
    source: str,
    preprocess: Mapping[str, Any] | None = None,
    evaluate: Mapping[str, Any] | None = None,
    generalize: Mapping[str, Any] | None = None,
    baselines: Mapping[str, Any] | None = None,
    imbalance: Mapping[str, Any] | None = None,
    transfer: Mapping[str, Any] | None = None,
    fidelity: Mapping[str, Any] | None = None,
    figures: tuple[str, ...] = (),
    environment: Mapping[str, Any] | None = None,
) -> str:
    """Markdown comparing our metrics with the paper's; sections appear for the inputs given."""
    lines = ["# laneintent report", "", _data_statement(source), ""]
    if preprocess:
        lines += _distribution(preprocess)
    if evaluate:
        lines += _adopted(evaluate) + _detection(evaluate)
    if generalize:
        lines += _generalization(generalize)
    if baselines:
        lines += _baselines(baselines)
    if imbalance:
        lines += _imbalance(imbalance)
    if transfer:
        lines += _transfer(transfer, evaluate)
    if fidelity:
        lines += _fidelity(fidelity)
    if environment:
        lines += _environment(environment)
    if figures:
        lines += ["## Figures", ""] + [f"- [{f}]({f})" for f in figures] + [""]
    return "\n".join(lines)
