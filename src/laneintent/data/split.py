"""Train/test split by vehicle, LK balancing, and the seed fan-out used for both.

The paper splits 75 % / 25 % by vehicle id so that no vehicle contributes windows to both sets
(§III-B), and balances its test set by discarding LK windows at random (authors: LK count = half
the LC count). A vehicle is the triple (site, recording, vehicle id): ids restart in every
NGSIM recording.

The one balancing rule — LK count = the mean count of the minority (LC) classes, rounded up,
the size of an MCBE bag's majority subset (Algorithm 1) — lives here: :func:`mean_minority_count`
(the arithmetic, also behind :func:`laneintent.models.ensemble.balanced_bag_size`),
:func:`balanced_lk_count`, :func:`balance` and :func:`seeded_balance` (the seeded stream that
``evaluate``, ``generalize``, the transfer experiments and the imbalance comparators share).
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np

from laneintent.data.labels import LCL, LCR, LK, N_CLASSES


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


def balance_lk(labels: np.ndarray, target: int, rng: np.random.Generator) -> np.ndarray:
    """Discard LK windows at random until ``target`` remain; return the kept indices, sorted.

    Lane-change windows are always kept; if there are at most ``target`` LK windows, all are
    kept. ``labels`` are label codes (:mod:`laneintent.data.labels` codes), shape ``(N,)``.

    Examples
    --------
    The authors' balanced test set keeps as many LK windows as the mean LC class count (what
    :func:`balance` does)::

        kept = balance_lk(labels, balanced_lk_count(labels), rng)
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


def mean_minority_count(minority_counts: Sequence[int]) -> int:
    """``⌈mean(minority_counts)⌉`` by exact integer ceiling; 0 for no classes.

    The size of a balanced majority subset: Algorithm 1's ``⌈(1/μ) Σ_j n_j+⌉`` over the ``μ``
    minority classes.

    Examples
    --------
    >>> mean_minority_count([5, 2]), mean_minority_count([3]), mean_minority_count([])
    (4, 3, 0)
    """
    total = int(sum(int(n) for n in minority_counts))
    n_classes = len(minority_counts)
    # Integer ceiling: equals math.ceil(total / n_classes) for these counts (n_classes <= 2 and
    # totals far below 2**53 for label vectors), and stays exact beyond.
    return -(-total // n_classes) if n_classes else 0


def balanced_lk_count(labels: np.ndarray) -> int:
    """LK windows of a balanced set: ``⌈mean over the LC classes present of their counts⌉``.

    The size of an MCBE bag's majority subset (Algorithm 1, ``μ`` minority classes); with both
    LC classes present it is ``⌈(n_LCL + n_LCR) / 2⌉``, the authors' "half the LC count". 0
    without LC windows. LK is the majority by definition here, whatever the counts (unlike
    :func:`~laneintent.models.ensemble.balanced_bag_size`, which takes the largest class).

    Parameters
    ----------
    labels
        Label codes, shape ``(N,)``.
    """
    counts = np.bincount(np.asarray(labels, dtype=np.int64), minlength=N_CLASSES)
    return mean_minority_count([int(counts[c]) for c in (LCL, LCR) if counts[c] > 0])


def balance(labels: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Remove LK windows at random down to :func:`balanced_lk_count`.

    Draws as :func:`balance_lk` (one ``rng.choice`` without replacement, only when there are
    more LK windows than the target).

    Parameters
    ----------
    labels
        Label codes, shape ``(N,)``.
    rng
        Source of the LK choice (see :func:`rng_for`).

    Returns
    -------
    kept, removed
        Sorted positions into ``labels``: the balanced set, and the LK windows removed from
        it; together they are every position, once.
    """
    labels = np.asarray(labels)
    kept = balance_lk(labels, balanced_lk_count(labels), rng)
    removed = np.setdiff1d(np.arange(len(labels)), kept, assume_unique=True)
    return kept, removed


def seeded_balance(labels: np.ndarray, seed: int,
                   purpose: str = "test") -> tuple[np.ndarray, np.ndarray]:
    """:func:`balance` with the generator ``rng_for(seed, "balance", purpose)``.

    The one stream of the balanced test sets: ``evaluate`` uses ``purpose="evaluate"``, and the
    imbalance comparators score on that same set by passing the same purpose.

    Parameters
    ----------
    labels
        Label codes, shape ``(N,)``.
    seed
        ``base.seed``.
    purpose
        Names the set (e.g. ``"evaluate"``, ``"generalize-i80"``).

    Returns
    -------
    kept, removed
        As :func:`balance`.
    """
    return balance(labels, rng_for(seed, "balance", purpose))


def vehicle_subset(vehicles: np.ndarray, share: float, rng: np.random.Generator) -> np.ndarray:
    """Positions of the windows of a random ``share`` of the vehicles: ``(M,)`` sorted.

    ``round(share * V)`` of the ``V`` distinct vehicles (at least one) are drawn without
    replacement, from the vehicles in sorted order, so the draw depends on the set of vehicles,
    not on the order of the windows. ``share = 1`` keeps every position and draws nothing. A
    vehicle keeps all its windows or none: the subset is as vehicle-disjoint from a test split
    as the set it comes from.

    Parameters
    ----------
    vehicles
        Vehicle key of each window, shape ``(N,)`` (``site/recording/id``).
    share
        Share of the vehicles kept, in (0, 1].
    rng
        Source of the choice (see :func:`rng_for`).
    """
    if not 0.0 < share <= 1.0:
        raise ValueError(f"share must be in (0, 1], got {share}")
    vehicles = np.asarray(vehicles)
    if share == 1.0:
        return np.arange(len(vehicles))
    distinct, inverse = np.unique(vehicles, return_inverse=True)
    n_kept = max(1, int(np.rint(share * len(distinct))))
    chosen = np.zeros(len(distinct), dtype=bool)
    chosen[rng.choice(len(distinct), size=n_kept, replace=False)] = True
    return np.flatnonzero(chosen[inverse])
