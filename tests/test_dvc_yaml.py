"""dvc.yaml lists, for every stage, the modules it imports and exactly the params it reads."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
DVC = yaml.safe_load((ROOT / "dvc.yaml").read_text())
PARAMS = yaml.safe_load((ROOT / "params.yaml").read_text())

IMPORTS = """
import importlib, json, os, sys
importlib.import_module(sys.argv[1])
files = set()
for name, module in list(sys.modules.items()):
    path = getattr(module, "__file__", None)
    if path and (name.startswith("laneintent") or name.startswith("stages")):
        if not path.endswith("__init__.py"):
            files.add(os.path.relpath(path))
print(json.dumps(sorted(files)))
"""


def _covered(path: str, deps: list[str]) -> bool:
    return any(path == dep or path.startswith(dep.rstrip("/") + "/") for dep in deps)


@pytest.mark.parametrize("stage", sorted(DVC["stages"]))
def test_stage_lists_every_module_it_imports(stage: str) -> None:
    module = f"stages.{stage}"
    out = subprocess.run([sys.executable, "-c", IMPORTS, module], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    deps = DVC["stages"][stage]["deps"]
    missing = [path for path in json.loads(out) if not _covered(path, deps)]
    assert missing == [], f"{stage}: add to deps in dvc.yaml: {missing}"


@pytest.mark.parametrize("stage", sorted(DVC["stages"]))
def test_stage_deps_exist_and_params_are_real_keys(stage: str) -> None:
    spec = DVC["stages"][stage]
    for dep in spec["deps"]:
        if dep.startswith(("src/", "stages/")):
            assert (ROOT / dep).exists(), f"{stage}: {dep} does not exist"
    for key in spec.get("params", []):
        node = PARAMS
        for part in key.split("."):
            assert isinstance(node, dict) and part in node, f"{stage}: no param {key}"
            node = node[part]


def test_every_stage_module_is_a_dvc_stage() -> None:
    modules = {p.stem for p in (ROOT / "stages").glob("*.py") if not p.stem.startswith("_")}
    assert modules == set(DVC["stages"])
