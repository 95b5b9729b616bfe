"""Tests of :mod:`laneintent.experiments.parallel`: parts in worker processes or here."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
import time
from functools import partial
from pathlib import Path

import pytest
import torch

from laneintent.errors import DataError
from laneintent.experiments.parallel import run_parts
from laneintent.models.training import seeded_torch

ROOT = Path(__file__).resolve().parents[2]


def seeded_draws(seed: int, n: int) -> tuple[list[float], int]:
    """Draws from torch's global RNG inside ``seeded_torch``, and the thread count seen."""
    with seeded_torch(seed, torch.device("cpu")):
        draws = torch.rand(n).tolist()
    return draws, torch.get_num_threads()


def failing(path: str) -> None:
    raise DataError("not a number: 'abc'", path=path, row=3, column="v_Vel")


@pytest.mark.parametrize("workers", [1, 2])
def test_results_come_back_in_order_with_the_threads_asked_for(workers: int) -> None:
    parts = [partial(seeded_draws, seed, n) for seed, n in ((0, 3), (1, 2), (2, 4))]
    results = run_parts(parts, workers=workers, threads=1)
    assert [len(draws) for draws, _ in results] == [3, 2, 4]
    assert [threads for _, threads in results] == [1, 1, 1]
    # What each part draws depends on its own seed only, not on where it ran.
    for (draws, _), seed in zip(results, (0, 1, 2), strict=True):
        assert draws == seeded_draws(seed, len(draws))[0]
    assert results[0][0][:2] != results[1][0]


def test_in_process_parts_leave_the_thread_count_as_it_was() -> None:
    before = torch.get_num_threads()
    (_, seen), = run_parts([partial(seeded_draws, 0, 1)], workers=1, threads=1)
    assert seen == 1
    assert torch.get_num_threads() == before


@pytest.mark.parametrize("workers", [1, 2])
def test_an_error_in_a_part_reaches_the_caller_with_its_one_line(workers: int) -> None:
    parts = [partial(seeded_draws, 0, 1), partial(failing, "windows/us101.parquet")]
    with pytest.raises(DataError) as caught:
        run_parts(parts, workers=workers, threads=1)
    assert str(caught.value) == ("windows/us101.parquet, row 3, column 'v_Vel': "
                                 "not a number: 'abc'")


def test_zero_workers_is_refused() -> None:
    with pytest.raises(ValueError, match="workers must be >= 1, got 0"):
        run_parts([], workers=0, threads=1)


def _pid_alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.slow
@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux")
def test_workers_die_with_a_sigkilled_parent(tmp_path: Path) -> None:
    script = tmp_path / "parent.py"
    script.write_text(textwrap.dedent(f"""
        from functools import partial
        from laneintent.experiments.parallel import run_parts
        from tests.experiments.test_parallel import record_pid_and_wait

        if __name__ == "__main__":
            run_parts([partial(record_pid_and_wait, {str(tmp_path)!r}, k) for k in range(2)],
                      workers=2, threads=1)
    """))
    paths = [str(ROOT), os.environ.get("PYTHONPATH", "")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}
    parent = subprocess.Popen([sys.executable, str(script)], cwd=ROOT, env=env)
    pid_files = [tmp_path / f"worker-{k}.pid" for k in range(2)]
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not all(f.exists() for f in pid_files):
        time.sleep(0.2)
    workers = [int(f.read_text()) for f in pid_files]
    assert all(_pid_alive(pid) for pid in workers)
    parent.kill()
    parent.wait()
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(_pid_alive(pid) for pid in workers):
        time.sleep(0.2)
    assert not any(_pid_alive(pid) for pid in workers)


def record_pid_and_wait(directory: str, k: int) -> None:
    """A part that announces its worker's pid, then outlasts any test."""
    path = Path(directory) / f"worker-{k}.pid"
    path.with_suffix(".tmp").write_text(str(os.getpid()))
    path.with_suffix(".tmp").rename(path)
    time.sleep(600)
