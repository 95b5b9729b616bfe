"""The window files the model stages read (``train_ae``, ``train_mcbe``, ``evaluate``, ...)."""

from __future__ import annotations

from pathlib import Path

from laneintent.errors import DataError


def window_files(windows: Path, sites: tuple[str, ...]) -> list[Path]:
    """``<windows>/<site>.parquet`` for each site; a one-line error if one is missing."""
    files = [windows / f"{site}.parquet" for site in sites]
    for path in files:
        if not path.exists():
            raise DataError("window file not found (run the preprocess stage)", path=path)
    return files
