"""``metrics/report.md`` (:func:`laneintent.evaluation.report.build_report`) on minimal inputs."""

from __future__ import annotations

from laneintent.evaluation import paper
from laneintent.evaluation.report import build_report


def lines_of(**inputs: object) -> list[str]:
    return build_report(**{"source": "sim", **inputs}).splitlines()


def interval(low: float, high: float) -> dict:
    return {"low": low, "high": high, "level": 0.95, "n_resamples": 10}


def balanced(accuracy: float, f1: float) -> dict:
    return {"multiclass": {"accuracy": accuracy,
                           "recall": {"LCL": 0.61, "LK": 0.62, "LCR": 0.63}},
            "adopted": {"f1": f1},
            "bootstrap": {"accuracy": interval(0.5, 0.6), "adopted_f1": interval(0.7, 0.8)}}


def events(n: int) -> dict:
    return {"n_events": n, "n_observed_ttlc_ge": {"1s": n - 1, "2s": n - 2},
            "flagged": {"ttlc_ge_1s": 0.75}, "median_lead_s": 2.2,
            "median_lead_s_observed_ttlc_ge": {"1s": 2.4, "2s": None}}


def test_the_data_source_is_stated_first() -> None:
    simulated = lines_of()
    assert simulated[0] == "# laneintent report"
    assert simulated[2].startswith("**The data is simulated.**")
    assert "not from the real NGSIM recordings" in simulated[2]
    real = lines_of(source="ngsim")
    assert real[2] == ("**The data is the real NGSIM US-101 and I-80 trajectory data** "
                       "(source `ngsim`).")
    assert "simulated" not in real[2]
    # Nothing given, no tables.
    assert not any(line.startswith("|") for line in simulated + real)


def test_distribution_and_adopted_metrics_beside_the_papers() -> None:
    preprocess = {"sites": {"i80": {"windows": {"LCL": 30, "LCR": 10, "LK": 160}}}}
    evaluate = {"n_members": 2, "by_members": [
        {"n_members": 2, "adopted": {"precision": 0.9, "recall": 0.99, "f1": 0.94,
                                     "accuracy": 0.8}}],
        "detection": {"member_index": 1, "member": {"earliest_detection_s": 2.0},
                      "ensemble": {"earliest_detection_s": 2.3}}}
    lines = lines_of(preprocess=preprocess, evaluate=evaluate)
    assert "| i80 | ours | 30 (15.0 %) | 10 (5.0 %) | 160 (80.0 %) |" in lines
    assert "| i80 | paper | 48284 (5.1 %) | 10938 (1.2 %) | 882017 (93.7 %) |" in lines
    assert not any(line.startswith("| us101 | ours") for line in lines)
    theirs = paper.ADOPTED_BY_MEMBERS[2]
    assert theirs == {"precision": 0.907, "recall": 0.986, "f1": 0.945, "accuracy": 0.827}
    assert ("| AE-SVM2 | 0.907 | 0.900 | -0.007 | 0.986 | 0.990 | +0.004 | 0.945 | 0.940 | "
            "-0.005 | 0.827 | 0.800 | -0.027 |") in lines
    assert "| AE-SVM20 | 0.911 | – | – | 0.991 | – | – | 0.949 | – | – | 0.834 | – | – |" in lines
    assert not any("bootstrap intervals" in line for line in lines)  # none given
    assert any("from TTLC 2.0 s for one random member (#1) and from 2.3 s for the 2-member "
               "ensemble (ensemble earlier by +0.3 s; paper: about +0.5 s" in line
               for line in lines)


def test_generalization_and_baselines_beside_the_papers() -> None:
    generalize = {"i80_to_us101": {"AE-SVM": {
        "precision": {"LCL": 0.11, "LK": 0.22, "LCR": 0.33},
        "recall": {"LCL": 0.44, "LK": 0.55, "LCR": 0.66}, "accuracy": 0.777}}}
    baselines = {"models": {"SP-CNN": {"precision": 0.8, "recall": 0.9, "f1": 0.85,
                                       "accuracy": 0.7, "lk_recall": 0.65}}}
    lines = lines_of(generalize=generalize, baselines=baselines)
    assert "## I80 model on US-101 data (paper Table \"I80 model on US-101 data\")" in lines
    at = lines.index("| AE-SVM | ours | 0.110 | 0.220 | 0.330 | 0.440 | 0.550 | 0.660 | 0.777 |")
    # Our row follows the paper's row of the same model and direction.
    assert lines[at - 1] == ("| AE-SVM | paper | 0.762 | 0.655 | 0.853 | 0.793 | 0.788 | "
                             "0.659 | 0.744 |")
    assert lines.count("| AE-SVM | ours | 0.110 | 0.220 | 0.330 | 0.440 | 0.550 | 0.660 | "
                       "0.777 |") == 1  # not in the other direction
    assert "| SP-CNN | paper | 0.881 | 0.988 | 0.931 | 0.785 | 0.776 |" in lines
    assert "| SP-CNN | ours | 0.800 | 0.900 | 0.850 | 0.700 | 0.650 |" in lines
    assert "| V-CNN | paper | 0.849 | 0.993 | 0.915 | 0.774 | 0.698 |" in lines
    assert not any(line.startswith("| V-CNN | ours") for line in lines)


def test_another_pair_gets_our_tables_and_a_skipped_study_its_reason() -> None:
    scores = {"precision": {"LCL": 0.1, "LK": 0.2, "LCR": 0.3},
              "recall": {"LCL": 0.4, "LK": 0.5, "LCR": 0.6}, "accuracy": 0.5}
    generalize = {"n_estimators": 5, "target_split": "all",
                  "us101_to_highd": {"test_windows": {"LCL": 1, "LK": 1, "LCR": 1},
                                     "AE-SVM": scores, "AE-SVM5*": scores}}
    lines = lines_of(generalize=generalize)
    assert "## us101 model on highd data" in lines
    at = lines.index("## us101 model on highd data")
    assert lines[at + 4:at + 6] == [
        "| AE-SVM | ours | 0.100 | 0.200 | 0.300 | 0.400 | 0.500 | 0.600 | 0.500 |",
        "| AE-SVM5* | ours | 0.100 | 0.200 | 0.300 | 0.400 | 0.500 | 0.600 | 0.500 |"]
    assert not any("I80 model on US-101 data" in line for line in lines)
    skipped = lines_of(generalize={"skipped": "generalize.pair ['us101', 'i80']: i80 not in "
                                              "base.sites ['us101']"})
    assert ("Skipped: generalize.pair ['us101', 'i80']: i80 not in base.sites ['us101']."
            in skipped)


def test_imbalance_transfer_and_fidelity_sections() -> None:
    imbalance = {"method_order": ["B", "A"], "methods": {
        "A": {**balanced(0.81, 0.91), "training_set": {"lk_share_used": 0.25}},
        "B": balanced(0.82, 0.92)}}
    transfer = {"sample": {"rows": 1234, "vehicles": 56, "site": "us101"},
                "clean": {"balanced": balanced(0.71, 0.87),
                          "n_windows": 300, "events": events(9),
                          "lk_false_alarm_rate": {"value": 0.12}},
                "noisy": {"balanced": balanced(0.65, 0.8), "n_windows": 300},
                "noisy_smoothed": {"balanced": balanced(0.73, 0.86), "n_windows": 290},
                "heavy": {"balanced": balanced(0.55, 0.7), "n_windows": 300},
                "heavy_smoothed": {"balanced": balanced(0.6, 0.75), "n_windows": 280}}
    fidelity = {"measures": {"speed": {"n_simulated": 10, "n_real": 20,
                                       "simulated": {"p50": 14.0, "p90": 20.0},
                                       "real": {"p50": 15.0, "p90": 21.0},
                                       "wasserstein": 0.5, "ks": 0.1}},
                "lane_changes_per_vehicle": {"simulated": 0.2, "real": 0.15}}
    lines = lines_of(imbalance=imbalance, transfer=transfer, fidelity=fidelity)
    rows = [line for line in lines if line.startswith("| A |") or line.startswith("| B |")]
    assert rows == [  # in method_order, not key order
        "| B | 0.610 | 0.620 | 0.630 | 0.820 | [0.500, 0.600] | 0.920 | [0.700, 0.800] |  |",
        "| A | 0.610 | 0.620 | 0.630 | 0.810 | [0.500, 0.600] | 0.910 | [0.700, 0.800] | 25% |",
    ]
    assert any("(1234 rows, 56 vehicles of NGSIM us101; never trained on)" in line
               for line in lines)
    assert ("| real sample | 300 | 0.710 | [0.500, 0.600] | 0.870 | [0.700, 0.800] | 0.610 | "
            "0.620 | 0.630 | 0.120 | 0.750 | 2.200 s |") in lines
    assert any(line.startswith("| real + noise | 300 | 0.650 |") for line in lines)
    assert any(line.startswith("| real + noise, input smoothed | 290 | 0.730 |")
               for line in lines)
    assert any(line.startswith("| real + heavy noise | 300 | 0.550 |") for line in lines)
    assert any(line.startswith("| real + heavy noise, input smoothed | 280 | 0.600 |")
               for line in lines)
    without = lines_of(transfer={key: part for key, part in transfer.items()
                                 if key not in ("noisy_smoothed", "heavy_smoothed")})
    # Without the median observed span (transfer files before it) the sentence ends earlier.
    assert not any("input smoothed |" in line for line in without)
    assert ("Real lane-change events: 9 with windows (8 observed at TTLC ≥ 1s, 7 observed at "
            "TTLC ≥ 2s); the median lead among events observed at TTLC ≥ 1s: 2.400 s, 2s: – s."
            in without)
    assert "Lane changes per vehicle: simulated 0.200, real 0.150." in lines
    fidelity["lane_changes_per_vehicle"].update(simulated_observed_s_per_vehicle=44.1,
                                                real_observed_s_per_vehicle=5.7)
    assert ("Lane changes per vehicle: simulated 0.200, real 0.150 (each vehicle observed on "
            "the counted lanes for 44.1 s simulated, 5.7 s real on average: per vehicle "
            "the two compare only as far as these agree; the rates per vehicle-hour do not "
            "depend on it).") in lines_of(fidelity=fidelity)
    assert not any(line.startswith("| neighbours:") for line in lines)
    fidelity["neighbour_lateral"] = {"own_lane_abs_dvy_lk": {
        "n_simulated": 30, "n_real": 4, "simulated": {"p50": 0.15, "p90": 0.46},
        "real": {"p50": 0.22, "p90": 0.89}, "wasserstein": 0.1, "ks": 0.19}}
    neighbours = lines_of(fidelity=fidelity)
    speed = neighbours.index("| speed | 10 | 20 | 14.000 | 15.000 | 20.000 | 21.000 | 0.500 "
                             "| 0.100 |")
    assert neighbours[speed + 1] == ("| neighbours: own_lane_abs_dvy_lk | 30 | 4 | 0.150 | "
                                     "0.220 | 0.460 | 0.890 | 0.100 | 0.190 |")
    assert not any(line.startswith("Every vehicle's |v_y|") for line in neighbours)
    fidelity["vehicle_lateral"] = {
        "near_change_s": 2.0, "time_share_near_changes": {"simulated": 0.012, "real": 0.062},
        "measures": {"abs_v_y_away_from_changes": {
            "n_simulated": 50, "n_real": 5, "simulated": {"p50": 0.12, "p90": 0.36},
            "real": {"p50": 0.14, "p90": 0.54}, "wasserstein": 0.05, "ks": 0.11}}}
    lateral = next(line for line in lines_of(fidelity=fidelity)
                   if line.startswith("Every vehicle's |v_y|"))
    assert lateral == ("Every vehicle's |v_y| (m/s, median / 90th percentile) at every frame of "
                       "the sample's stretch, away from changes: simulated 0.120 / 0.360, real "
                       "0.140 / 0.540 (KS 0.110). Share of vehicle-time within 2 s of a change: "
                       "simulated 0.012, real 0.062.")
    assert not any(line.startswith("Autocorrelation of v_y") for line in lines_of(
        fidelity=fidelity))
    fidelity["vehicle_lateral"]["v_y_autocorrelation_away"] = {
        "lag_s": [0.1, 0.3], "simulated": [0.93, 0.84], "real": [0.64, 0.21],
        "real_ci_low": [0.55, 0.1], "real_ci_high": [0.7, None], "bootstrap_level": 0.95}
    correlated = lines_of(fidelity=fidelity)
    after = correlated.index(lateral)
    assert correlated[after + 2] == (
        "Autocorrelation of v_y away from changes, simulated against real (95 % bootstrap "
        "over the real vehicles) at a lag of 0.1 s: 0.930 against 0.640 [0.550, 0.700]; "
        "0.3 s: 0.840 against 0.210 [0.100, –]: how soon the lateral velocity forgets "
        "itself.")
    assert not any(line.startswith("Share of frames whose v_y jumps") for line in correlated)
    fidelity["vehicle_lateral"]["jump_share"] = {
        "threshold_m_s": 0.5, "simulated": {"away": 0.005, "near": 0.019},
        "real": {"away": 0.12, "near": 0.286}, "real_ci_low": {"away": 0.108, "near": 0.223},
        "real_ci_high": {"away": 0.132, "near": None}}
    jumpy = lines_of(fidelity=fidelity)
    assert jumpy[jumpy.index(lateral) + 4] == (
        "Share of frames whose v_y jumps at least 0.5 m/s from the 0.8 s before (what a "
        "window's last step shows), simulated against real (bootstrap over the real "
        "vehicles): away from changes 0.005 against 0.120 [0.108, 0.132]; near one 0.019 "
        "against 0.286 [0.223, –].")
    share = fidelity["vehicle_lateral"]["jump_share"]
    share["before_change_s"] = 4.0
    for name, toward, against in (("simulated", 0.003, 0.001), ("real", 0.2, 0.05),
                                  ("real_ci_low", 0.15, 0.03), ("real_ci_high", 0.25, 0.07)):
        share[name].update(before_change_toward=toward, before_change_against=against)
    directed = lines_of(fidelity=fidelity)
    assert directed[directed.index(lateral) + 4].endswith(
        "near one 0.019 against 0.286 [0.223, –]; in the 4 s before a crossing toward the new "
        "lane 0.003 against 0.200 [0.150, 0.250], toward the old one 0.001 against 0.050 "
        "[0.030, 0.070].")
    transfer["clean"]["events"]["median_observed_s"] = 2.9
    spanned = lines_of(imbalance=imbalance, transfer=transfer, fidelity=fidelity)
    assert ("Real lane-change events: 9 with windows (8 observed at TTLC ≥ 1s, 7 observed at "
            "TTLC ≥ 2s); the median lead among events observed at TTLC ≥ 1s: 2.400 s, 2s: – s; "
            "the median observed span, which no predictor's median lead can exceed: 2.900 s."
            in spanned)
    assert ("| speed | 10 | 20 | 14.000 | 15.000 | 20.000 | 21.000 | 0.500 | 0.100 |" in lines)
    assert "Lane changes per vehicle: simulated 0.200, real 0.150." in lines
    assert not any(line.startswith("| event | side |") for line in lines)
    transfer["clean"]["event_rows"] = [
        {"event": "us101/excerpt/7@120", "side": "LCR", "observed_s": 3.3,
         "first_flag_s": 2.3, "lead_s": 2.2, "predicted": {"LCL": 10, "LK": 1, "LCR": 22}}]
    listed = lines_of(transfer=transfer)
    at = listed.index("| event | side | observed | first flag | lead | predicted LCL / LK / LCR |")
    assert listed[at + 2] == "| us101/excerpt/7@120 | LCR | 3.3 s | 2.3 s | 2.2 s | 10 / 1 / 22 |"


def test_figures_are_linked() -> None:
    lines = lines_of(figures=("plots/a.png", "plots/b.png"))
    at = lines.index("## Figures")
    assert lines[at + 2:at + 4] == ["- [plots/a.png](plots/a.png)",
                                    "- [plots/b.png](plots/b.png)"]


def test_fidelity_section_tables_the_left_right_balance() -> None:
    fidelity = {"measures": {}, "lane_changes_per_vehicle": {"simulated": 0.2, "real": 0.15},
                "lane_change_direction": {
                    "i80": {"simulated": {"left": 30, "right": 0, "left_per_right": None}},
                    "us101": {"simulated": {"left": 18, "right": 10, "left_per_right": 1.8},
                              "real": {"left": 5, "right": 8, "left_per_right": 0.625},
                              "target": {"left": 550, "right": 350, "left_per_right": 1.571}}}}
    lines = lines_of(fidelity=fidelity)
    assert "| i80 | 30 / 0 (–) | – | – |" in lines
    assert "| us101 | 18 / 10 (1.8) | 5 / 8 (0.6) | 550 / 350 (1.6) |" in lines


def test_fidelity_section_tables_the_lane_change_profile_and_the_added_noise() -> None:
    entry = {"n_events_simulated": 40, "n_events_real": 4, "n_observed_simulated": [40, 40],
             "n_observed_real": [3, 4], "simulated_median": [0.2, 0.8],
             "real_median": [0.1, None], "real_ci_low": [0.05, None],
             "real_ci_high": [0.3, None], "outside_s": []}
    fidelity = {"measures": {}, "lane_changes_per_vehicle": {},
                "lane_change_profile": {"offsets_s": [-1.0, 0.0], "bootstrap_level": 0.95,
                                        "left": entry, "right": entry,
                                        "both": {**entry, "outside_s": [-1.0]}},
                "added_noise_lk_abs_v_y": {
                    "simulated": {"p10": 0.0, "p50": 0.09, "p90": 0.3},
                    "real": {"p10": 0.0, "p50": 0.094, "p90": 0.42, "ks_to_simulated": 0.07},
                    "real_noisy": {"p10": 0.1, "p50": 0.44, "p90": 1.23,
                                   "ks_to_simulated": 0.56},
                    "real_noisy_smoothed": {"p10": 0.02, "p50": 0.15, "p90": 0.5,
                                            "ks_to_simulated": 0.21}}}
    heavy = {**fidelity, "added_noise_lk_abs_v_y": {
        **fidelity["added_noise_lk_abs_v_y"],
        "real_heavy": {"p10": 0.1, "p50": 0.53, "p90": 1.32, "ks_to_simulated": 0.6},
        "real_heavy_smoothed": {"p10": 0.05, "p50": 0.23, "p90": 0.59,
                                "ks_to_simulated": 0.3}}}
    noise = next(line for line in lines_of(fidelity=heavy)
                 if line.startswith("Lane keepers' |v_y|"))
    assert noise.endswith("(KS 0.210); with the heavy noise of `transfer.heavy_noise` 0.530 / "
                          "1.320 (KS 0.600), input smoothed 0.230 / 0.590 (KS 0.300).")
    lines = lines_of(fidelity=fidelity)
    assert ("| -1.0 | 0.200 | 0.100 [0.050, 0.300] (n=3) | 0.200 | 0.100 [0.050, 0.300] (n=3) "
            "| 0.200 | 0.100 [0.050, 0.300] (n=3) |") in lines
    assert ("| +0.0 | 0.800 | – [–, –] (n=4) | 0.800 | – [–, –] (n=4) | 0.800 "
            "| – [–, –] (n=4) |") in lines
    assert ("Simulated median outside the real interval at (s): both: -1.0; left: none; "
            "right: none.") in lines
    noise = next(line for line in lines if line.startswith("Lane keepers' |v_y|"))
    assert "with the added noise of `transfer.added_noise` 0.440 / 1.230 (KS 0.560)" in noise
    assert noise.endswith("with the input smoothed (`transfer.input_smoothing`) 0.150 / 0.500 "
                          "(KS 0.210).")


def test_fidelity_section_tables_where_the_lane_changes_happen() -> None:
    from laneintent.evaluation.fidelity import compare_moves

    real = {"2>3": 3, "6>5": 1}
    moves = {"sample_span_m": [0.0, 287.1],
             "sample_span": compare_moves({"5>6": 6, "6>5": 2, "2>3": 2}, real,
                                          frozenset({6}), 0.95),
             "whole_section": compare_moves({"5>6": 6, "2>3": 14}, real, frozenset({6}),
                                            0.95)}
    lines = lines_of(fidelity={"measures": {}, "lane_changes_per_vehicle": {},
                               "lane_change_moves": moves})
    assert any(line.startswith("Lane changes by move (from > to lane): simulated where the "
                               "real sample was recorded (local_y 0–287 m; 10 events) and over "
                               "the whole section (20), against the 4 real ones")
               for line in lines)
    # Rows in lane order; a move one side lacks shows a share of 0 or no real events.
    rows = [line for line in lines if line.startswith("| ") and ">" in line.split("|")[1]]
    assert rows == ["| 2>3 | 0.200 | 0.700 | 3 |", "| 5>6 | 0.600 | 0.300 | 0 |",
                    "| 6>5 | 0.200 | 0.000 | 1 |"]
    summary = next(line for line in lines if line.startswith("Total variation distance"))
    assert summary.startswith("Total variation distance of the move shares: 0.600 (sample "
                              "span), 0.300 (whole section).")
    assert "simulated 0.800 (sample span), 0.300 (whole section); real 0.250 [0.006, 0.806]" \
        in summary
    assert not any(line.startswith("How often") for line in lines)  # no vehicle-hours given
    moves["sample_span"] = compare_moves({"5>6": 6, "6>5": 2, "2>3": 2}, real, frozenset({6}),
                                         0.95, (2.0, 0.5))
    lines = lines_of(fidelity={"measures": {}, "lane_changes_per_vehicle": {},
                               "lane_change_moves": moves})
    rate = next(line for line in lines if line.startswith("How often"))
    assert rate == ("How often: lane changes per vehicle-hour observed on the counted lanes of "
                    "the sample span (simulated 2.000 h, real 0.500 h): simulated 5.000, real "
                    "8.000 [2.180, 20.483]; outside lane 6: simulated 1.000, real 6.000 "
                    "[1.237, 17.535] (95 % exact Poisson).")
