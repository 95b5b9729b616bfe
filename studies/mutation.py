"""Mutation testing of the result-bearing modules -> studies/results/mutation.json.

A quality check of the test suite, run by hand (not on every CI run): mutmut plants small
bugs (an operator flipped, a constant changed, an argument dropped) one at a time in the
modules whose output is a published number and runs the tests that cover the mutated
function. Every mutant ends in one category (``docs/testing.md``, "Mutation testing"):

- ``killed``: a test run by mutmut failed (or crashed) on it;
- ``killed_outside``: no test mutmut runs fails, but a named test that mutmut cannot see
  (one that starts a fresh interpreter, which imports the unmutated package) does: this script
  runs that test in a fresh process on the mutant and on the unmutated code, and counts it only
  when it fails on the first and passes on the second;
- ``timed_out``: the tests did not finish within mutmut's limit (listed);
- ``equivalent``: no valid input can tell it from the original (the reason is recorded);
- ``equivalent_under_config``: equivalent only for some configurations (which is recorded);
  counted as not detected;
- ``survived``: everything else, including a classification whose recorded diff no longer
  matches the mutant (the code changed since it was judged).

The headline rate is detected / (generated - equivalent), detected = killed + killed_outside
+ timed_out; ``strict_rate`` leaves the timeouts out. Classifications live in
``studies/mutation_classified.json``: ``{mutant: {"category", "reason", "removed", "added",
"config"?, "test"?}}``, with the diff they were judged on.

The modules and the tests run against them are ``[tool.mutmut]`` in ``pyproject.toml``.
mutmut works in ``mutants/`` (git-ignored) beside the sources and never edits them.

Usage::

    python studies/mutation.py              # fresh run over the committed code
    python studies/mutation.py --reuse      # keep mutants/ results of unchanged functions
    python studies/mutation.py --no-run     # summarise the results mutants/ holds
"""

from __future__ import annotations

import json
import os
import platform
import re
import shutil
import subprocess
import sys
import time
from collections import Counter
from importlib.metadata import version
from pathlib import Path

import typer

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from laneintent.artifacts import write_json

ROOT = Path(__file__).resolve().parent.parent
CATEGORIES = ("killed", "killed_outside", "timed_out", "equivalent", "equivalent_under_config",
              "survived")
CLASSIFIABLE = ("equivalent", "equivalent_under_config", "killed_outside")
# mutmut's own statuses (mutmut.stats.status_by_exit_code) -> the category before review.
TOOL_CATEGORY = {
    "killed": "killed",
    "caught by type check": "killed",
    "segfault": "killed",       # the test process crashed on the mutant: detected
    "timeout": "timed_out",
    "survived": "survived",
    "no tests": "survived",
    "suspicious": "survived",   # an unreliable result is not a detection
    "skipped": "survived",
}
INCOMPLETE = ("not checked", "check was interrupted by user")
_RESULT_LINE = re.compile(r"^\s*(?P<name>[\w.\u01c1]+__mutmut_\d+): (?P<status>.+?)\s*$")

app = typer.Typer(add_completion=False, help=__doc__)


def mutmut(*args: str) -> str:
    """Run the mutmut CLI in the project root; its stdout."""
    done = subprocess.run([sys.executable, "-m", "mutmut", *args], cwd=ROOT, text=True,
                          capture_output=True, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if done.returncode != 0:
        raise SystemExit(f"mutmut {' '.join(args)} failed ({done.returncode}):\n"
                         f"{done.stdout[-2000:]}{done.stderr[-2000:]}")
    return done.stdout


def parse_results(text: str) -> dict[str, str]:
    """``mutmut results --all true`` -> {mutant name: status}."""
    statuses = {}
    for line in text.splitlines():
        match = _RESULT_LINE.match(line)
        if match:
            statuses[match["name"]] = match["status"]
    return statuses


def module_of(mutant: str) -> str:
    """``laneintent.evaluation.metrics.x_confusion__mutmut_6`` ->
    ``laneintent.evaluation.metrics``."""
    return mutant.rsplit(".", 1)[0]


def parse_diff(diff: str) -> tuple[str, list[str], list[str]]:
    """A unified diff of one mutant -> (file, removed lines, added lines), lines stripped."""
    path = ""
    removed, added = [], []
    for row in diff.splitlines():
        if row.startswith("--- ") and not path:
            path = row[4:].strip().removeprefix("a/")
        elif row.startswith("-") and not row.startswith("---"):
            removed.append(row[1:].strip())
        elif row.startswith("+") and not row.startswith("+++"):
            added.append(row[1:].strip())
    return path, removed, added


def location(mutant: str) -> dict[str, object]:
    """File, line and the changed lines of one mutant (from ``mutmut show``)."""
    path, removed, added = parse_diff(mutmut("show", mutant))
    return {"file": path, "line": source_line(path, mutant, removed), "removed": removed,
            "added": added}


def source_line(path: str, mutant: str, removed: list[str]) -> int | None:
    """Line in ``path`` of the first changed line, searched from the mutated function's def
    (mutmut's diff numbers lines from the function's start)."""
    function = re.split(r"[.\u01c1]", mutant.split("__mutmut_")[0])[-1].removeprefix("x_")
    try:
        lines = (ROOT / path).read_text().splitlines()
    except OSError:
        return None
    start = next((i for i, text in enumerate(lines)
                  if re.match(rf"\s*(async\s+)?def {re.escape(function)}\(", text)), 0)
    if removed:
        for i in range(start, len(lines)):
            if lines[i].strip() == removed[0]:
                return i + 1
    return start + 1


def validate_classified(classified: dict[str, dict], source: str) -> None:
    """Each entry has a known category, a reason and the diff it was judged on; a
    ``killed_outside`` one names its test and an ``equivalent_under_config`` one its config."""
    for name, entry in classified.items():
        where = f"{source}: {name}"
        if not isinstance(entry, dict):
            raise SystemExit(f"{where}: expected an object with category and reason")
        if entry.get("category") not in CLASSIFIABLE:
            raise SystemExit(f"{where}: category must be one of {', '.join(CLASSIFIABLE)}, "
                             f"got {entry.get('category')!r}")
        missing = [key for key in ("reason", "removed", "added") if key not in entry]
        needs = {"killed_outside": "test", "equivalent_under_config": "config"}
        if entry["category"] in needs and not entry.get(needs[entry["category"]]):
            missing.append(needs[entry["category"]])
        if missing:
            raise SystemExit(f"{where}: missing {', '.join(missing)}")


def run_outside(mutant: str, test: str, mutants_dir: Path) -> int:
    """Exit status of ``pytest TEST`` in a fresh process on mutmut's copy of the code with
    ``mutant`` active ("" for the unmutated code); its own subprocesses inherit both."""
    env = {**os.environ, "MUTANT_UNDER_TEST": mutant, "PYTHONWARNINGS": "ignore",
           "PYTHONPATH": os.pathsep.join([str(mutants_dir / "src"), str(mutants_dir),
                                          os.environ.get("PYTHONPATH", "")])}
    done = subprocess.run([sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider",
                           test], cwd=mutants_dir, env=env, capture_output=True, text=True)
    return done.returncode


def judged_on(entry: dict, where: dict[str, object]) -> bool:
    """Whether a review was made on the mutant's current diff (else the code changed since)."""
    return (entry["removed"], entry["added"]) == (where["removed"], where["added"])


def categorise(status: str, where: dict[str, object], entry: dict | None,
               outside: tuple[int, int] | None = None) -> tuple[str, str | None]:
    """One mutant's category and, where a review was set aside, why.

    ``status`` is mutmut's, ``where`` the mutant's current diff, ``entry`` its recorded
    classification (or None) and ``outside`` the exit statuses of the named test on the
    mutant and on the unmutated code (for ``killed_outside``)."""
    if status in INCOMPLETE:
        raise SystemExit(f"mutant {status}: the run did not finish; rerun with --reuse")
    category = TOOL_CATEGORY.get(status, "survived")
    if category != "survived" or status not in ("survived", "no tests") or entry is None:
        return category, None
    if not judged_on(entry, where):
        return "survived", "the recorded diff no longer matches the mutant (code changed)"
    if entry["category"] == "killed_outside":
        if outside is None:
            return "survived", f"{entry['test']} was not run"
        with_mutant, without = outside
        if without != 0:
            return "survived", f"{entry['test']} fails on the unmutated code ({without})"
        if with_mutant == 0:
            return "survived", f"{entry['test']} passes on the mutant"
    return entry["category"], None


def counts(categories: list[str]) -> dict[str, object]:
    """Per-category counts and the rates over them."""
    tally = Counter(categories)
    generated = len(categories)
    result: dict[str, object] = {"generated": generated,
                                 **{c: tally.get(c, 0) for c in CATEGORIES}}
    judged = generated - tally.get("equivalent", 0)
    strict = tally.get("killed", 0) + tally.get("killed_outside", 0)
    result["rate"] = round((strict + tally.get("timed_out", 0)) / judged, 4) if judged else None
    result["strict_rate"] = round(strict / judged, 4) if judged else None
    return result


def summarise(statuses: dict[str, str], locations: dict[str, dict], classified: dict[str, dict],
              outside: dict[str, tuple[int, int]]) -> tuple[dict[str, object], dict[str, str]]:
    """Counts overall and per module, and every mutant that was not killed by the tool, with
    its location, mutmut's status, its category and the recorded reason; and each mutant's
    category."""
    category_of, listed = {}, []
    for name in sorted(statuses):
        entry = classified.get(name)
        category, set_aside = categorise(statuses[name], locations.get(name, {}), entry,
                                         outside.get(name))
        category_of[name] = category
        if category == "killed" and statuses[name] != "segfault":
            continue
        row = {"mutant": name, "tool_status": statuses[name], "category": category,
               **locations.get(name, {})}
        if entry and category == entry["category"]:
            row.update({k: entry[k] for k in ("reason", "config", "test") if k in entry})
        if set_aside:
            row["classification_set_aside"] = set_aside
        listed.append(row)
    modules = sorted({module_of(n) for n in statuses})
    total = counts(list(category_of.values()))
    return {
        **total,
        "unclassified_survivors": sum(1 for r in listed if r["category"] == "survived"),
        "modules": {m: counts([c for n, c in category_of.items() if module_of(n) == m])
                    for m in modules},
        "not_killed_by_the_tool": listed,
    }, category_of


def git(*args: str) -> str:
    """A git command's stdout in the project root ("" where git is not available)."""
    done = subprocess.run(["git", *args], cwd=ROOT, text=True, capture_output=True)
    return done.stdout.strip() if done.returncode == 0 else ""


@app.command()
def main(
    out: Path = typer.Option(ROOT / "studies/results/mutation.json", help="Output JSON."),
    statuses_out: Path = typer.Option(ROOT / "studies/results/mutation_statuses.json",
                                      help="Every mutant's mutmut status and category."),
    classified_file: Path = typer.Option(ROOT / "studies/mutation_classified.json",
                                         help="Reviewed survivors: {mutant: classification}."),
    reuse: bool = typer.Option(False, help="Keep mutants/ (mutmut re-tests changed code only)."),
    run: bool = typer.Option(True, help="Run mutmut (--no-run: summarise mutants/ as it is)."),
    max_children: int = typer.Option(os.cpu_count() or 1, help="Mutants tested at once."),
) -> None:
    """Run mutmut over ``[tool.mutmut]`` and write the summary JSON."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mutmut"]
    classified = (json.loads(classified_file.read_text()) if classified_file.exists() else {})
    validate_classified(classified, classified_file.name)
    commit = git("rev-parse", "HEAD")
    tested = ["src", *config.get("pytest_add_cli_args_test_selection", [])]
    dirty = git("status", "--porcelain", "--", *tested)
    wall_s = None
    if run:
        if not reuse:
            shutil.rmtree(ROOT / "mutants", ignore_errors=True)
        start = time.perf_counter()
        mutmut("run", "--max-children", str(max_children))
        wall_s = round(time.perf_counter() - start, 1)
    statuses = parse_results(mutmut("results", "--all", "true"))
    if not statuses:
        raise SystemExit("mutmut reported no mutants")
    candidates = [n for n, s in statuses.items() if s not in ("killed", "caught by type check")]
    locations = {n: location(n) for n in candidates}
    outside = {}
    for name in candidates:
        entry = classified.get(name)
        if entry and entry["category"] == "killed_outside" and judged_on(entry, locations[name]):
            outside[name] = (run_outside(name, entry["test"], ROOT / "mutants"),
                             run_outside("", entry["test"], ROOT / "mutants"))
    summary, category_of = summarise(statuses, locations, classified, outside)
    result = {
        "tool": f"mutmut {version('mutmut')}",
        "commit": commit or None,
        "source_tree": git("rev-parse", "HEAD:src") or None,
        "uncommitted_changes": bool(dirty),
        "mutated": config.get("only_mutate", []),
        "tests": config.get("pytest_add_cli_args_test_selection", []),
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version()},
        "wall_s": wall_s,
        "fresh": run and not reuse,
        **summary,
    }
    write_json(result, out)
    write_json({n: {"tool_status": statuses[n], "category": category_of[n]}
                for n in sorted(statuses)}, statuses_out)
    typer.echo(f"mutation: {result['generated']} mutants, rate {result['rate']:.1%} "
               f"(strict {result['strict_rate']:.1%}); "
               + ", ".join(f"{c} {result[c]}" for c in CATEGORIES)
               + f"; {result['unclassified_survivors']} unclassified -> {out}", err=True)


if __name__ == "__main__":
    app()
