"""Train/test split by vehicle, LK balancing, and the seed fan-out used for both.

The paper splits 75 % / 25 % by vehicle id so that no vehicle contributes windows to both sets
(§III-B), and balances its test set by discarding LK windows at random (authors: LK count = half
the LC count). A vehicle is the triple (site, recording, vehicle id): ids restart in every
NGSIM recording.
"""

from __future__ import annotations

import zlib

import numpy as np

from laneintent.data.labels import LK


def rng_for(seed: int, *keys: str | int) -> np.random.Generator:
    """An independent generator for one purpose, from the one ``base.seed``.

    ``keys`` name the purpose and the data (e.g. ``"lk_keep", "us101", "0750am-0805am"``);
    strings enter through CRC-32, so the stream does not depend on Python's hash seed, on the
    order in which recordings are processed, or on how many run in parallel.
    """
    words = [int(seed)]
    for key in keys:
        words.append(zlib.crc32(key.encode()) if isinstance(key, str) else int(key))
    return np.random.default_rng(np.random.SeedSequence(words))


def split_vehicles(
    n_vehicles: int,
    test_fraction: float,
    rng: np.random.Generator,
    strata: np.ndarray | None = None,
) -> np.ndarray:
    """Choose the test vehicles: a boolean mask of shape ``(n_vehicles,)``.

    Within each stratum (all vehicles together when ``strata`` is None) exactly
    ``round(test_fraction * n)`` vehicles, drawn without replacement, are test vehicles. The
    preprocess stage stratifies by "has a lane-change window", so both splits get their share
    of the rare lane-changing vehicles even in small recordings.

    Parameters
    ----------
    n_vehicles
        Number of vehicles; index ``i`` of the result belongs to vehicle ``i`` of the caller's
        (fixed, e.g. sorted) order.
    test_fraction
        Share of test vehicles, in (0, 1).
    rng
        Source of the random choice (see :func:`rng_for`).
    strata
        Optional stratum label per vehicle, shape ``(n_vehicles,)``.
    """
    if not 0.0 < test_fraction < 1.0:
        raise ValueError(f"test_fraction must be in (0, 1), got {test_fraction}")
    is_test = np.zeros(n_vehicles, dtype=bool)
    if strata is None:
        strata = np.zeros(n_vehicles)
    strata = np.asarray(strata)
    if strata.shape != (n_vehicles,):
        raise ValueError(f"strata must have shape ({n_vehicles},), got {strata.shape}")
    for stratum in np.unique(strata):
        members = np.flatnonzero(strata == stratum)
        n_test = int(np.rint(test_fraction * len(members)))
        is_test[rng.choice(members, size=n_test, replace=False)] = True
    return is_test


def split_labels(is_test: np.ndarray) -> np.ndarray:
    """``"train"``/``"test"`` strings for a boolean test mask (same shape)."""
    return np.where(is_test, "test", "train")


def balance_lk(labels: np.ndarray, target: int, rng: np.random.Generator) -> np.ndarray:
    """Discard LK windows at random until ``target`` remain; return the kept indices, sorted.

    Lane-change windows are always kept; if there are at most ``target`` LK windows, all are
    kept. ``labels`` are label codes (:mod:`laneintent.data.labels` codes), shape ``(N,)``.

    Examples
    --------
    The authors' balanced test set keeps half as many LK as LC windows::

        n_lc = int(np.sum(labels != LK))
        kept = balance_lk(labels, n_lc // 2, rng)
    """
    labels = np.asarray(labels)
    if target < 0:
        raise ValueError(f"target must be >= 0, got {target}")
    lk = np.flatnonzero(labels == LK)
    if len(lk) > target:
        lk = rng.choice(lk, size=target, replace=False)
    kept = np.concatenate([np.flatnonzero(labels != LK), lk])
    kept.sort()
    return kept
