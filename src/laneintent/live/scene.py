"""A SUMO scene stepped in-process through libsumo (or through TraCI when libsumo is missing).

libsumo runs SUMO inside this process (one scene at a time per process); TraCI talks to a SUMO
child over a socket, the same API a few times slower per call. Vehicle states come from
subscriptions made when a vehicle departs, so one step costs one call for all vehicles.
"""

from __future__ import annotations

from types import ModuleType

import numpy as np

from laneintent.errors import LaneintentError
from laneintent.live.tracking import SceneVehicles


def sumo_api() -> ModuleType:
    """``libsumo`` if installed, else ``traci``; a one-line error if neither is."""
    try:
        import libsumo

        return libsumo
    except ImportError:
        pass
    try:
        import traci

        return traci
    except ImportError:
        raise LaneintentError("laneintent live needs libsumo or traci: "
                              "pip install libsumo==1.28.0") from None


class SumoScene:
    """One running SUMO simulation; use as a context manager (it closes SUMO on exit).

    ``command``: the SUMO command line (:func:`laneintent.data.sources.sim.scene_command`).
    """

    def __init__(self, command: list[str]) -> None:
        self.api = sumo_api()
        self.command = command
        self._open = False
        c = self.api.constants
        self._vars = (c.VAR_POSITION, c.VAR_SPEED, c.VAR_ACCELERATION, c.VAR_TYPE)

    def __enter__(self) -> SumoScene:
        self.api.start(self.command)
        self._open = True
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._open:
            self.api.close()
            self._open = False

    @property
    def time_s(self) -> float:
        """Simulation time after the last step (s)."""
        return float(self.api.simulation.getTime())

    def step(self) -> None:
        """Advance one step (0.1 s) and subscribe the vehicles that departed in it."""
        self.api.simulationStep()
        for name in self.api.simulation.getDepartedIDList():
            self.api.vehicle.subscribe(name, self._vars)

    def vehicles(self) -> SceneVehicles:
        """Every vehicle on the road after the last step, sorted by SUMO id."""
        results = self.api.vehicle.getAllSubscriptionResults()
        names = sorted(results)
        position_var, speed_var, accel_var, type_var = self._vars
        n = len(names)
        position = np.empty((n, 2))
        speed = np.empty(n)
        accel = np.empty(n)
        for i, name in enumerate(names):
            values = results[name]
            position[i] = values[position_var]
            speed[i] = values[speed_var]
            accel[i] = values[accel_var]
        vtype = np.array([results[name][type_var] for name in names], dtype=object)
        return SceneVehicles(sumo_id=np.array(names, dtype=object), x=position[:, 0],
                             y=position[:, 1], speed=speed, acceleration=accel, vtype=vtype)
