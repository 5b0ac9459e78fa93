"""The built-in simulator as a vehicle: the sim/ world plus the app/control firmware, in process."""
from __future__ import annotations

from sim.simulator import SimConfig, Simulator, true_disturbance

from app.control.firmware import FlightController


class SimVehicle:
    """One ``tick()`` = measure → observe → control → one physics step."""

    source = "sim"

    def __init__(self, sim_config: SimConfig, controller: FlightController, sim: Simulator | None = None) -> None:
        """``sim``: a simulator already built from ``sim_config`` to use instead of a new one — one that
        several vehicles share must never be ticked (app.headless.fly's lean batch flights only read
        its start)."""
        self.sim = sim if sim is not None else Simulator(sim_config)
        self.fc = controller
        self.dt_s = sim_config.dt_s
        self.measurement = self.sim.measure()

    def tick(self) -> None:
        m = self.sim.measure()
        self.measurement = m
        cmd = self.fc.update(m, self.dt_s)
        self.sim.step(cmd)

    def true_disturbance(self) -> tuple[float, float, float]:
        """δ_true at the last tick (the firmware's nominal inertia, as DESIGN defines it)."""
        return true_disturbance(self.sim.truth, self.fc.model.inertia_kg_m2)

    def reset(self) -> None:
        self.sim.reset()
        self.fc.reset()
        self.measurement = self.sim.measure()
