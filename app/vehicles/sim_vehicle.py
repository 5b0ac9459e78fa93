"""The built-in simulator as a vehicle: the sim/ world plus the app/control firmware, in process."""
from __future__ import annotations

from sim.simulator import SimConfig, Simulator, true_disturbance

from app.control.faults import RECORD, AlertLog, EpisodeRule
from app.control.firmware import FlightController
from app.control.tick_driver import Override, Recorder, Reference, drive_tick


class SimVehicle:
    """One ``tick()`` = measure → observe → control → one physics step (app/control/tick_driver.py),
    its alert episodes in ``alerts`` by ``episodes`` (default: a recorded flight's rule)."""

    source = "sim"

    def __init__(self, sim_config: SimConfig, controller: FlightController, sim: Simulator | None = None,
                 episodes: EpisodeRule = RECORD) -> None:
        """``sim``: a simulator already built from ``sim_config`` to use instead of a new one — one that
        several vehicles share must never be ticked (app.headless.fly's lean batch flights only read
        its start)."""
        self.sim = sim if sim is not None else Simulator(sim_config)
        self.fc = controller
        self.dt_s = sim_config.dt_s
        self.alerts = AlertLog(episodes)
        self.measurement = self.sim.measure()

    def tick(self, reference: Reference | None = None, override: Override | None = None,
             recorder: Recorder | None = None) -> None:
        """One tick; the hooks as ``drive_tick`` takes them."""
        self.measurement = drive_tick(self.sim, self.fc, self.dt_s, self.alerts, reference, override, recorder)

    def alert_texts(self) -> list[str]:
        """The operator's lines of the alert episodes so far."""
        return self.alerts.texts()

    def true_disturbance(self) -> tuple[float, float, float]:
        """δ_true at the last tick (the firmware's nominal inertia, as DESIGN defines it)."""
        return true_disturbance(self.sim.truth, self.fc.model.inertia_kg_m2)

    def reset(self) -> None:
        self.sim.reset()
        self.fc.reset()
        self.alerts.clear()
        self.measurement = self.sim.measure()
