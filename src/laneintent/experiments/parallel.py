"""Independent experiment parts side by side, in worker processes with one thread each.

The ``baselines`` stage (the paper's protocol and the imbalance comparators) and the
``generalize`` stage (its two directions) consist of parts that share nothing but their input
files. On a 2-core machine one thread per part and the parts in parallel beat either part with
two threads: the small torch and BLAS problems here scale badly across threads, whose workers
spin waiting for each other (``baselines.threads``).

A part is a picklable callable without arguments (a :func:`functools.partial` of a
module-level function) that reads its own input, so nothing large crosses process boundaries.
Workers are *spawned*, not forked: a forked child would inherit torch's and OpenMP's thread
pools in whatever state the parent left them. Every part seeds its own random streams from
``base.seed`` and torch's global RNG is only used inside ``seeded_torch`` blocks, so a part
gives the same result in a worker as in the calling process: ``workers`` changes how fast a
stage runs, never what it writes. Workers die with the stage, even when it is SIGKILLed
(:func:`laneintent.processes.die_with`).
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from typing import TypeVar

from laneintent.processes import die_with

T = TypeVar("T")


def _start_worker(parent_pid: int, threads: int) -> None:
    # A killed stage must not leave its workers computing (and holding gigabytes) behind.
    die_with(parent_pid)
    limit_threads(threads)


def limit_threads(threads: int) -> None:
    """Set torch's and every BLAS/OpenMP pool's thread count for the rest of the process.

    ``threads`` 0 leaves the libraries' defaults.
    """
    if threads <= 0:
        return
    import torch
    from threadpoolctl import threadpool_limits

    torch.set_num_threads(threads)
    threadpool_limits(threads)


def pin_torch_threads() -> None:
    """Fix torch's thread count at its current value for the rest of the process.

    ``torch.set_num_threads`` also switches MKL's dynamic threading off. Left on (MKL's
    default, and torch's until a count is set), MKL may run a matrix product on fewer threads
    while the machine is busy, which sums it in another order: ``train_ae`` on a loaded
    machine gave other weights from the same windows and seed (final loss 0.053867 against
    0.053794, 2026-12-16), and every stage after it other metrics.
    """
    import torch

    torch.set_num_threads(torch.get_num_threads())


@contextmanager
def limited_threads(threads: int) -> Iterator[None]:
    """:func:`limit_threads` for the block only (the calling process gets its counts back)."""
    if threads <= 0:
        yield
        return
    import torch
    from threadpoolctl import threadpool_limits

    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        with threadpool_limits(threads):
            yield
    finally:
        torch.set_num_threads(previous)


def run_parts(parts: Sequence[Callable[[], T]], *, workers: int, threads: int) -> list[T]:
    """Run ``parts`` and return their results in the order given.

    Parameters
    ----------
    parts
        Picklable callables without arguments (see the module docstring).
    workers
        Processes at once; 1 runs every part here, one after the other (no process is
        started). More workers than parts start one per part.
    threads
        torch and BLAS threads of every part (0 = the libraries' defaults), the same in a worker
        and here, so that results do not depend on ``workers``.

    An exception raised by a part is raised here, after the other running parts finished.
    """
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(parts) <= 1:
        with limited_threads(threads):
            return [part() for part in parts]
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(workers, len(parts)), mp_context=context,
                             initializer=_start_worker,
                             initargs=(os.getpid(), threads)) as pool:
        futures = [pool.submit(part) for part in parts]
        return [future.result() for future in futures]
