"""Atomic writes: outputs appear complete or not at all."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` only on success.

    A failure inside the block removes the temporary file, so an earlier good ``path`` is
    never replaced by a partial one.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        # mkstemp creates 0600; give the output the permissions a plain open() would.
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    finally:
        if tmp.exists():
            tmp.unlink()


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's process: alive
        return True
    return True


def remove_stale_staging(target: Path) -> list[Path]:
    """Remove staging directories of ``target`` left by a process that no longer runs.

    A killed stage (SIGKILL, power loss) cannot clean up after itself; its staging directory
    ``.<name>.<pid>.<random>`` names the process, so the next run removes it when that
    process is gone. Returns the removed directories.
    """
    removed = []
    pattern = re.compile(rf"\.{re.escape(target.name)}\.(\d+)\.[^.]+$")
    for candidate in target.parent.glob(f".{target.name}.*"):
        match = pattern.match(candidate.name)
        if match and candidate.is_dir() and not _pid_alive(int(match.group(1))):
            shutil.rmtree(candidate, ignore_errors=True)
            removed.append(candidate)
    return removed


@contextlib.contextmanager
def atomic_directory(path: str | Path) -> Iterator[Path]:
    """Yield an empty staging directory beside ``path``; swap it in for ``path`` on success.

    On failure the staging directory is removed and an existing ``path`` is left as it was;
    staging directories of killed earlier runs are removed first
    (:func:`remove_stale_staging`).
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_staging(target)
    staging = Path(tempfile.mkdtemp(prefix=f".{target.name}.{os.getpid()}.",
                                    dir=target.parent))
    try:
        yield staging
        os.chmod(staging, 0o777 & ~_umask())
        if target.exists():
            shutil.rmtree(target)
        staging.rename(target)
    finally:
        if staging.exists():
            shutil.rmtree(staging, ignore_errors=True)


def write_parquet(table: pa.Table, path: str | Path) -> None:
    """Write ``table`` to ``path`` atomically (zstd-compressed Parquet)."""
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp, compression="zstd")


def write_json(obj: Any, path: str | Path) -> None:
    """Write ``obj`` as indented, key-sorted JSON atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, sort_keys=True) + "\n")


def write_text(text: str, path: str | Path) -> None:
    """Write ``text`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


TIMING_KEYS = frozenset({"fit_s", "wall_s", "sim_wall_s", "sumo_wall_s"})
"""Keys whose values are wall-clock seconds: they differ on every run."""


def split_timings(result: Any) -> tuple[Any, Any]:
    """``(result without timing keys, the timing keys alone)``, recursively through dicts.

    Tracked metrics must change only when results change; timings go to a file of their own.
    """
    if not isinstance(result, dict):
        return result, None
    kept: dict[str, Any] = {}
    timings: dict[str, Any] = {}
    for key, value in result.items():
        if key in TIMING_KEYS:
            timings[key] = value
            continue
        rest, inner = split_timings(value)
        kept[key] = rest
        if inner:
            timings[key] = inner
    return kept, timings
