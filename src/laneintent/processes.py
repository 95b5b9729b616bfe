"""Child processes that do not outlive the stage that started them."""

from __future__ import annotations

import ctypes
import os
import signal


def die_with_parent() -> None:
    """Ask Linux to SIGKILL the calling process when its parent dies.

    Call it first thing in a child (a SUMO run before ``exec``, a worker process of
    :mod:`laneintent.experiments.parallel`). A ``finally`` cannot run when the stage is
    SIGKILLed, so without this the children would go on computing — or writing into a staging
    directory nobody will read. A no-op off Linux.
    """
    try:
        libc = ctypes.CDLL("libc.so.6", use_errno=True)
    except OSError:
        return
    pr_set_pdeathsig = 1
    libc.prctl(pr_set_pdeathsig, signal.SIGKILL, 0, 0, 0)


def die_with(parent_pid: int) -> None:
    """:func:`die_with_parent`, and exit at once if ``parent_pid`` died before that took effect
    (the child was then re-parented, so the death signal would never come)."""
    die_with_parent()
    if os.getppid() != parent_pid:
        os._exit(1)
