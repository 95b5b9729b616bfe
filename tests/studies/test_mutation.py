"""``studies/mutation.py``: each mutant's category, the rates over them, the review file."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.studies.loader import load_study

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def study():
    return load_study("mutation")


WHERE = {"file": "src/m.py", "line": 3, "removed": ["a < b"], "added": ["a <= b"]}


def _entry(category: str, **extra) -> dict:
    return {"category": category, "reason": "why", "removed": ["a < b"], "added": ["a <= b"],
            **extra}


def test_parse_results_reads_names_with_class_separators(study) -> None:
    text = ("    laneintent.m.x_f__mutmut_1: killed\n"
            "    laneintent.m.x\u01c1C\u01c1fit__mutmut_12: no tests\n"
            "garbage line\n")
    assert study.parse_results(text) == {"laneintent.m.x_f__mutmut_1": "killed",
                                         "laneintent.m.x\u01c1C\u01c1fit__mutmut_12": "no tests"}


def test_parse_diff_keeps_changed_lines_only(study) -> None:
    diff = ("# name: survived\n--- src/laneintent/m.py\n+++ src/laneintent/m.py\n@@ -1,3 +1,3 @@\n"
            " def f(a, b):\n-    return a < b\n+    return a <= b\n")
    assert study.parse_diff(diff) == ("src/laneintent/m.py", ["return a < b"],
                                      ["return a <= b"])


@pytest.mark.parametrize(("status", "category"), [
    ("killed", "killed"), ("caught by type check", "killed"), ("segfault", "killed"),
    ("timeout", "timed_out"), ("survived", "survived"), ("no tests", "survived"),
    ("suspicious", "survived"), ("skipped", "survived"),
])
def test_tool_status_without_review(study, status, category) -> None:
    assert study.categorise(status, WHERE, None) == (category, None)


def test_a_review_applies_only_to_survivors(study) -> None:
    # A timed-out or killed mutant keeps the tool's verdict whatever the review file says.
    assert study.categorise("timeout", WHERE, _entry("equivalent")) == ("timed_out", None)
    assert study.categorise("killed", WHERE, _entry("equivalent")) == ("killed", None)
    assert study.categorise("survived", WHERE, _entry("equivalent")) == ("equivalent", None)
    assert study.categorise("no tests", WHERE, _entry("equivalent_under_config", config="c")) \
        == ("equivalent_under_config", None)
    # A suspicious result is not reviewed: rerun it instead.
    assert study.categorise("suspicious", WHERE, _entry("equivalent")) == ("survived", None)


def test_a_review_of_another_diff_is_set_aside(study) -> None:
    moved = {**WHERE, "added": ["a > b"]}
    category, why = study.categorise("survived", moved, _entry("equivalent"))
    assert category == "survived" and "no longer matches" in why


@pytest.mark.parametrize(("outside", "category", "why"), [
    ((1, 0), "killed_outside", None),               # fails on the mutant, passes without
    ((0, 0), "survived", "passes on the mutant"),
    ((1, 1), "survived", "fails on the unmutated code"),
    (None, "survived", "was not run"),
])
def test_killed_outside_needs_the_named_test_to_fail_on_the_mutant_only(
        study, outside, category, why) -> None:
    entry = _entry("killed_outside", test="tests/t.py::test_x")
    got, reason = study.categorise("survived", WHERE, entry, outside)
    assert got == category
    assert (reason is None) if why is None else (why in reason)


def test_an_unfinished_run_is_refused(study) -> None:
    with pytest.raises(SystemExit, match="did not finish"):
        study.categorise("not checked", WHERE, None)


def test_rates_leave_equivalents_out_and_timeouts_out_of_the_strict_one(study) -> None:
    categories = (["killed"] * 14 + ["killed_outside"] * 2 + ["timed_out"] * 2
                  + ["equivalent"] * 4 + ["equivalent_under_config"] + ["survived"] * 1)
    got = study.counts(categories)
    assert got["generated"] == 24
    assert sum(got[c] for c in study.CATEGORIES) == 24
    # judged = 24 - 4 equivalent = 20; detected = 14 + 2 + 2 = 18; strict = 16.
    assert got["rate"] == 0.9 and got["strict_rate"] == 0.8


def test_summarise_lists_every_mutant_the_tool_did_not_kill(study) -> None:
    statuses = {"laneintent.a.x_f__mutmut_1": "killed", "laneintent.a.x_f__mutmut_2": "survived",
                "laneintent.b.x_g__mutmut_1": "timeout", "laneintent.b.x_g__mutmut_2": "survived"}
    locations = {n: WHERE for n in statuses}
    classified = {"laneintent.a.x_f__mutmut_2": _entry("equivalent")}
    summary, category_of = study.summarise(statuses, locations, classified, {})
    assert category_of == {"laneintent.a.x_f__mutmut_1": "killed",
                           "laneintent.a.x_f__mutmut_2": "equivalent",
                           "laneintent.b.x_g__mutmut_1": "timed_out",
                           "laneintent.b.x_g__mutmut_2": "survived"}
    assert [r["mutant"] for r in summary["not_killed_by_the_tool"]] == [
        "laneintent.a.x_f__mutmut_2", "laneintent.b.x_g__mutmut_1", "laneintent.b.x_g__mutmut_2"]
    assert summary["not_killed_by_the_tool"][0]["reason"] == "why"
    assert summary["unclassified_survivors"] == 1
    assert summary["modules"]["laneintent.a"]["rate"] == 1.0     # 1 of 1 judged
    assert summary["modules"]["laneintent.b"]["rate"] == 0.5     # timeout detected, 1 survived
    assert summary["modules"]["laneintent.b"]["strict_rate"] == 0.0


@pytest.mark.parametrize(("entry", "message"), [
    ("equivalent", "expected an object"),
    ({"category": "maybe", "reason": "r", "removed": [], "added": []}, "category must be"),
    ({"category": "equivalent", "removed": [], "added": []}, "missing reason"),
    ({"category": "killed_outside", "reason": "r", "removed": [], "added": []}, "missing test"),
    ({"category": "equivalent_under_config", "reason": "r", "removed": [], "added": []},
     "missing config"),
])
def test_the_review_file_is_validated(study, entry, message) -> None:
    with pytest.raises(SystemExit, match=message):
        study.validate_classified({"laneintent.a.x_f__mutmut_1": entry}, "classified.json")


def test_the_committed_review_file_is_valid(study) -> None:
    import json
    path = ROOT / "studies" / "mutation_classified.json"
    classified = json.loads(path.read_text())
    study.validate_classified(classified, path.name)
    assert all(name.startswith("laneintent.") and "__mutmut_" in name for name in classified)
