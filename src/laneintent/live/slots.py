"""Dense array rows for arbitrary vehicle ids, so per-vehicle state grows with the number of
vehicles seen, not with the largest id (a replayed recording may number vehicles sparsely)."""

from __future__ import annotations

import numpy as np


class Slots:
    """Row of each vehicle id in the per-vehicle arrays, assigned in order of first use."""

    def __init__(self) -> None:
        self._slot: dict[int, int] = {}

    def __len__(self) -> int:
        return len(self._slot)

    def __call__(self, vehicle: np.ndarray) -> np.ndarray:
        """Slots ``(n,)`` of ``vehicle`` ``(n,)``; new ids get the next free slots."""
        slot = self._slot
        out = np.empty(len(vehicle), dtype=np.int64)
        for i, vehicle_id in enumerate(np.asarray(vehicle).tolist()):
            found = slot.get(vehicle_id)
            if found is None:
                found = slot[vehicle_id] = len(slot)
            out[i] = found
        return out
