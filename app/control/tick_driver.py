"""One control tick of a simulated vehicle: the sequence every Python flight path flies.

``drive_tick`` is measure → (measurement override) → (recorder) → control → physics step, with the
setpoint from a reference hook first and the controller's faults fed into the flight's ``AlertLog``
(app/control/faults.py) after the step, stamped with the simulated time. ``SimVehicle.tick``
(app/vehicles/sim_vehicle.py) calls it, and through it the dashboard's loop (app/live/flight.py,
with a sensor-fault override), the live survey and the batch survey's per-tick loop (their
reference and camera as hooks) and ``gustguard fly``'s per-tick flight; the MAVLink vehicle
emulator calls it itself for its ticks in the air (app/vehicles/mavlink_vehicle/vehicle.py: its
frame's mixer in the plant, its guidance and camera as the recorder hook). The compiled loops
(app/headless/hover_loop.py, lanes_loop.py, app/survey/mission_loop.py) fly the same sequence in
numba; the tests hold them to this one.
"""
from __future__ import annotations

from typing import Callable, Optional, Protocol

from app.control.faults import AlertLog


class Plant(Protocol):
    """What the driver needs of a simulator (sim/simulator.py ``Simulator``)."""

    t_s: float

    def measure(self): ...

    def step(self, thrust_cmd_n) -> None: ...


class Controller(Protocol):
    """What the driver needs of a flight controller (app/control/firmware.py ``FlightController``)."""

    setpoint: object
    faults: int  # the last tick's Fault flags
    oscillation: object  # its OscillationMonitor (``rms_deg``: an oscillation episode's figure)

    def update(self, m, dt_s: float): ...


#: the setpoint of this tick, or None to keep the one in force
Reference = Callable[[], Optional[object]]
#: the measurement the controller is given instead of the sensors' (a broken sensor)
Override = Callable[[object], object]
#: sees the measurement before the controller does, with the plant still at the measured instant (a
#: recorder, a camera; guidance that sets the setpoint from it)
Recorder = Callable[[object], None]


def drive_tick(plant: Plant, controller: Controller, dt_s: float, alerts: AlertLog,
               reference: Reference | None = None, override: Override | None = None,
               recorder: Recorder | None = None):
    """Fly one tick (see the module docstring); the measurement the controller was given."""
    if reference is not None:
        sp = reference()
        if sp is not None:
            controller.setpoint = sp
    m = plant.measure()
    if override is not None:
        m = override(m)
    if recorder is not None:
        recorder(m)
    plant.step(controller.update(m, dt_s))
    faults = controller.faults
    if faults:
        alerts.feed(faults, plant.t_s, controller.oscillation.rms_deg)
    return m
