"""Wall time of the default ``dvc repro``, stage by stage -> ``metrics/bench_repro.json``.

The developers' target: the default pipeline within 10 minutes on a 2-core laptop. This runs
``dvc repro --force`` of a clean clone of the current commit (committed files only, so what is
measured is what a user who clones gets) in a temporary directory with its own empty DVC cache,
streams DVC's output and timestamps each ``Running stage '<name>'`` line: a stage's time runs
from its line to the next stage's (the last one's to the end), so it includes DVC's hashing and
bookkeeping of that stage and the Python start-up of its command.

Recorded: ``total_s``, ``stages`` (seconds per stage, in the order run), ``budget_s`` and
``within_budget``, ``commit``, ``cpus``, the 1-minute load average before and after (on a
shared machine the wall time depends on what else runs) and ``cpu_s`` (user + system time of
the whole repro: the figure that depends least on the machine's other load).

Usage::

    python benchmarks/repro.py                      # HEAD -> metrics/bench_repro.json
    python benchmarks/repro.py --set download.sim.duration_s=600 --out /tmp/repro_600.json
    python benchmarks/repro.py --keep /tmp/repro    # keep the clone (and its outputs)

``--set key=value`` (repeatable) edits the clone's ``params.yaml`` first, as ``dvc exp run -S``
would, to time a candidate default before adopting it.
"""

from __future__ import annotations

import os
import re
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import typer
import yaml

from laneintent.artifacts import write_json

ROOT = Path(__file__).resolve().parents[1]
STAGE_LINE = re.compile(r"^Running stage '([^']+)'")
app = typer.Typer(add_completion=False, help=__doc__)


def stage_seconds(events: list[tuple[float, str]], end: float) -> dict[str, float]:
    """Seconds per stage from ``(time, stage)`` start events, each ending at the next start.

    >>> stage_seconds([(0.0, "a"), (2.5, "b")], 4.0)
    {'a': 2.5, 'b': 1.5}
    """
    bounds = [t for t, _ in events[1:]] + [end]
    return {name: round(stop - start, 1)
            for (start, name), stop in zip(events, bounds, strict=True)}


def set_params(params_path: Path, assignments: list[str]) -> dict[str, object]:
    """Apply ``key.sub=value`` assignments (YAML values) to ``params_path``; return them parsed."""
    params = yaml.safe_load(params_path.read_text())
    applied: dict[str, object] = {}
    for assignment in assignments:
        key, sep, raw = assignment.partition("=")
        if not sep:
            raise typer.BadParameter(f"--set {assignment!r}: expected key=value")
        *parents, leaf = key.split(".")
        node = params
        for part in parents:
            if not isinstance(node, dict) or part not in node:
                raise typer.BadParameter(f"--set {assignment!r}: params.yaml has no {key!r}")
            node = node[part]
        if not isinstance(node, dict) or leaf not in node:
            raise typer.BadParameter(f"--set {assignment!r}: params.yaml has no {key!r}")
        node[leaf] = applied[key] = yaml.safe_load(raw)
    params_path.write_text(yaml.safe_dump(params, sort_keys=False))
    return applied


@app.command()
def main(
    out: Path = typer.Option(ROOT / "metrics" / "bench_repro.json", help="JSON written here"),
    budget_s: float = typer.Option(600.0, help="target wall time of the default repro"),
    set_: list[str] = typer.Option([], "--set", help="params.yaml key=value for the clone"),
    keep: Path | None = typer.Option(None, help="clone here and keep it (must not exist)"),
) -> None:
    """Time a forced ``dvc repro`` of a clean clone of HEAD, stage by stage."""
    commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, check=True,
                            capture_output=True, text=True).stdout.strip()
    scratch = None if keep else tempfile.mkdtemp(prefix="laneintent-repro-")
    clone = keep if keep else Path(scratch) / "repo"
    if clone.exists():
        raise typer.BadParameter(f"--keep {clone}: already exists")
    try:
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        applied = set_params(clone / "params.yaml", set_) if set_ else {}
        # An empty cache of its own: nothing is restored from the user's runs.
        subprocess.run([sys.executable, "-m", "dvc", "config", "--local", "cache.dir",
                        str(clone / ".dvc-bench-cache")], cwd=clone, check=True)
        # The clone's own library, not the one the environment's editable install points at.
        env = {**os.environ, "PYTHONUNBUFFERED": "1",
               "PYTHONPATH": os.pathsep.join([str(clone / "src"), str(clone)])}
        load_before = os.getloadavg()[0]
        children_before = resource.getrusage(resource.RUSAGE_CHILDREN)
        events: list[tuple[float, str]] = []
        started = time.perf_counter()
        with subprocess.Popen([sys.executable, "-m", "dvc", "repro", "--force"], cwd=clone,
                              env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              text=True) as process:
            assert process.stdout is not None
            tail: list[str] = []
            for line in process.stdout:
                match = STAGE_LINE.match(line)
                if match:
                    events.append((time.perf_counter() - started, match.group(1)))
                    print(f"{events[-1][0]:7.1f} s  {match.group(1)}", flush=True)
                tail = [*tail, line.rstrip()][-20:]
            code = process.wait()
        total = time.perf_counter() - started
        if code != 0:
            raise SystemExit(f"dvc repro failed (exit {code}):\n" + "\n".join(tail))
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (children.ru_utime - children_before.ru_utime
               + children.ru_stime - children_before.ru_stime)
        result = {
            "commit": commit,
            "params_set": applied,
            "cpus": os.cpu_count(),
            "load_average_1min": [round(load_before, 2), round(os.getloadavg()[0], 2)],
            "total_s": round(total, 1),
            "cpu_s": round(cpu, 1),
            "stages": stage_seconds(events, total),
            "budget_s": budget_s,
            "within_budget": total <= budget_s,
        }
        write_json(result, out)
        print(f"total {total:.0f} s (budget {budget_s:.0f} s) -> {out}")
    finally:
        if scratch:
            shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    app()
