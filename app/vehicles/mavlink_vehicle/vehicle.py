"""``MavlinkVehicle``: the simulated flight controller behind ``gustguard vehicle``.

Threads: the *flight thread* runs measure → firmware → physics at the physics rate in
real time, handles incoming messages between ticks and queues telemetry; one *I/O
thread* (``MavlinkIO``) owns the connection, parses incoming traffic into a queue and
writes what the flight thread queued. The network can never stall the physics: the
flight thread never touches the socket and never waits on a queue.

Startup state: disarmed, landed at home (NED origin = ground level at the paper's GNSS
reference point), in POSCTL. ARM + MAV_CMD_NAV_TAKEOFF (or mode AUTO.TAKEOFF) climbs to
the takeoff altitude (default 10 m) and holds there (AUTO.LOITER). ``--start hover``
boots armed and hovering at that altitude instead (like the dashboard's built-in sim).
"""
from __future__ import annotations

import collections
import threading
import time
from typing import Optional

from sim.ground import GroundContact
from sim.sensors import Measurement
from sim.simulator import SimConfig, true_disturbance

from app.control.faults import LIVE, alert_text
from app.control.firmware import FlightController, Setpoint
from app.control.params import PARAM_SPECS, default_gains, updated_gains
from app.control.tick_driver import drive_tick
from app.vehicles import px4_modes as px4
from app.vehicles.mavlink_common import MavlinkIO
from app.vehicles.mavlink_signing import SigningPolicy
from app.vehicles.mavlink_vehicle.battery import Battery
from app.vehicles.mavlink_vehicle import flavour
from app.vehicles.mavlink_vehicle.config import VehicleConfig
from app.vehicles.mavlink_vehicle.failsafe import GcsLink, check_link_losses
from app.vehicles.mavlink_vehicle.flight_modes import FlightModes
from app.vehicles.mavlink_vehicle.frame import FrameMixer
from app.vehicles.mavlink_vehicle.guidance import guide
from app.vehicles.mavlink_vehicle.inbound import handle_message
from app.vehicles.mavlink_vehicle.mission import VehicleMission
from app.vehicles.mavlink_vehicle.params import ParamList, param_value_message
from app.vehicles.mavlink_vehicle.output import VehicleOutput
from app.vehicles.mavlink_vehicle.statustext import SEV_CRITICAL, SEV_ERROR, SEV_WARNING
from app.vehicles.mavlink_vehicle.streams import StreamSchedule
from app.vehicles.mavlink_vehicle.telemetry import messages_for_tick
from app.vehicles.sim_vehicle import SimVehicle

MAX_CATCH_UP_S = 0.1
INBOUND_MAX = 2000  # queued incoming messages beyond this are dropped (a flood)
INBOUND_BUDGET_S = 0.0005  # time spent on incoming messages between two physics steps at most

IDLE_THRUST_FRACTION = 0.05  # armed on the ground, motors spin at idle
AUTO_DISARM_PREFLIGHT_S = 10.0  # PX4 COM_DISARM_PRFLT
AUTO_DISARM_LAND_S = 2.0  # PX4 COM_DISARM_LAND


class FramePlant:
    """The simulator behind the vehicle's motors, as ``drive_tick``'s Plant: ``step`` mixes the
    firmware's command onto this frame's motors (``motor_cmd``: what SERVO_OUTPUT_RAW shows) and
    steps the simulator with them; ``t_s`` is the vehicle's clock (its alert episodes' time)."""

    def __init__(self, vehicle: "MavlinkVehicle") -> None:
        self._v = vehicle

    @property
    def t_s(self) -> float:
        return self._v.t_s

    def measure(self) -> Measurement:
        return self._v.sim.measure()

    def step(self, thrust_cmd_n) -> None:
        v = self._v
        v.motor_cmd = v.mixer.frame_thrusts(thrust_cmd_n)
        v.sim.step(v.mixer.plant_thrusts(v.motor_cmd))


class MavlinkVehicle(FlightModes, VehicleOutput):
    """The simulated flight controller: ``start()`` runs it in two threads, ``stop()`` ends them.

    All else runs on the flight thread. The protocol modules of this package read the
    vehicle's state and act through ``set_mode``, ``arm``, ``disarm``, ``statustext``,
    ``queue_out`` and ``log``; they see it as ``host.VehicleHost``, a Protocol this class satisfies
    (every member they use is declared there).
    """

    def __init__(self, config: VehicleConfig | None = None, log=None) -> None:
        self.config = config or VehicleConfig()
        c = self.config
        self._log_line = log
        self.sysid, self.compid = c.system_id, c.component_id
        self.rate_hz = c.rate_hz
        self.dt_s = 1.0 / c.rate_hz
        self._inbound: collections.deque = collections.deque()  # I/O thread appends, flight thread pops
        self.rx_dropped = 0
        self.io = MavlinkIO(c.connection, self.sysid, self.compid, on_messages=self._on_io_messages,
                            on_status=lambda text: self.log(text), name="gustguard-vehicle-io",
                            signing_key=c.signing_key, allow_unsigned=SigningPolicy(ground=False))
        self._stop = threading.Event()
        self._thread: Optional[threading.Thread] = None
        self.ticks = 0
        self.overruns = 0
        self.handler_errors = 0
        self.streams = StreamSchedule(c.rate_hz, on_request_only=c.autopilot == "ardupilot")
        self._init_output()
        self.param_list = ParamList()
        self.mission = VehicleMission()  # kept across a simulation rebuild
        self.heartbeat_sent_s = -1e9  # monotonic s (telemetry.messages_for_tick)
        self._plant = FramePlant(self)  # reads the simulator and mixer in force (a rebuild replaces them)
        self._build()

    # -- construction ------------------------------------------------------------
    def _build(self) -> None:
        c = self.config
        hover = c.start == "hover"
        start = (0.0, 0.0, -c.takeoff_altitude_m) if hover else (0.0, 0.0, 0.0)
        sim_config = SimConfig(wind=c.wind, rate_hz=c.rate_hz, start_position_ned_m=start, seed=c.seed, plant=c.plant)
        self.gains = updated_gains(default_gains(), {"comp_en": 0.0}) if c.stock else default_gains()
        fc = FlightController(gains=self.gains, observer=c.observer)
        fc.setpoint = Setpoint(position_ned_m=start)
        self.vehicle = SimVehicle(sim_config, fc, episodes=LIVE)  # its alert episodes: the operator's rule
        self.fc = fc
        self.sim = self.vehicle.sim
        self.t_max_n = fc.model.motor_thrust_max_n
        self.ground = GroundContact(self.sim.airframe.mass_kg)
        if not hover:
            self.sim.motor_thrust_n[:] = 0.0
        self.mode = px4.MODE_LOITER if hover else px4.MODE_POSCTL
        self.ap_mode = flavour.boot_mode(hover)  # the ArduCopter mode number shown (ardupilot flavour)
        self.mixer = FrameMixer(c.frame, fc.model.arm_m, fc.model.yaw_per_thrust_m, fc.model.motor_thrust_max_n)
        self.armed = hover
        self.flying = hover
        self.hold = (start, 0.0)  # (position NED, yaw) for POSCTL/LOITER
        self.target_alt_m = c.takeoff_altitude_m
        self.takeoff_ne = (0.0, 0.0)
        self.sp_d = start[2]
        self.rtl_phase = "return"
        # ("position", pos, vel, yaw) | ("velocity", vel, yaw) | ("attitude", eta, thrust)
        self.offboard_sp: Optional[tuple] = None
        self.offboard_last_s = -1e9
        self.carrot: Optional[tuple[float, float, float]] = None
        self.gcs = GcsLink()
        self.arm_time_s = 0.0
        self.contact = 0.0
        self.landed_since_s = None
        self.battery = Battery()
        self.disturbance = (0.0, 0.0, 0.0)
        self.measurement = self.sim.measure()
        self.motor_cmd = self.mixer.frame_thrusts(self.fc.motor_cmd_n) if hover else (0.0, 0.0, 0.0, 0.0)
        self.epoch_unix = time.time()
        self.cpu_load = 0.0

    # -- lifecycle --------------------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self.io.start()
        self._thread = threading.Thread(target=self._run, name="gustguard-vehicle-flight", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self.io.close()

    def __enter__(self):
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    @property
    def t_s(self) -> float:
        return self.ticks * self.dt_s

    @property
    def ekf_ready(self) -> bool:
        """Past the pre-arm delay: a position estimate, arming allowed."""
        return self.t_s >= self.config.prearm_s

    def log(self, text: str) -> None:
        if self._log_line is not None:
            self._log_line(f"[vehicle {self.t_s:8.3f} s] {text}")

    # -- the I/O thread hands messages over -------------------------------------------
    def _on_io_messages(self, batch: list, now: float) -> None:
        if len(self._inbound) > INBOUND_MAX:  # a flood: drop rather than fall behind or grow without bound
            self.rx_dropped += len(batch)
            return
        self._inbound.extend(batch)

    # -- the flight thread ------------------------------------------------------------
    def _run(self) -> None:
        rate = self.rate_hz
        dt = self.dt_s
        t0 = time.perf_counter()
        self.epoch_unix = time.time() - self.t_s
        k0 = self.ticks
        busy = 0.0
        busy_t0 = t0
        while not self._stop.is_set():
            self._drain_inbound()
            now = time.perf_counter()
            due = int((now - t0) * rate) - (self.ticks - k0)
            if due > MAX_CATCH_UP_S * rate:  # far behind (starved CPU): slip time, do not race
                self.overruns += due
                k0 -= due  # the skipped ticks count as done
                self.epoch_unix += due * dt
                due = 0
            w0 = time.perf_counter()
            for _ in range(due):
                try:
                    self._tick()
                except Exception as exc:  # the firmware never dies: report, land safe state
                    self.handler_errors += 1
                    self.statustext(f"simulation error: {exc!r}; vehicle reset", SEV_CRITICAL, key="simerr")
                    self._build_after_crash()
                out = messages_for_tick(self)
                if out:
                    self.io.send_many(out)
            busy += time.perf_counter() - w0
            if now - busy_t0 >= 1.0:
                self.cpu_load = busy / (now - busy_t0)
                busy, busy_t0 = 0.0, now
            sleep = t0 + (self.ticks - k0 + 1) * dt - time.perf_counter()
            if sleep > 0:
                time.sleep(min(sleep, 0.002))

    def _build_after_crash(self) -> None:
        """A fresh plant and firmware after a simulation error, keeping what a reboot of the
        simulation must not undo: the link, the clock, the parameters the operator set, the
        battery's charge and the GCS-link state."""
        kept = (self.io, self.ticks, self.epoch_unix, self.gains, self.battery, self.gcs)
        self._build()
        self.io, self.ticks, self.epoch_unix, gains, self.battery, self.gcs = kept
        self.fc.set_gains(gains)
        self.gains = self.fc.gains

    def _drain_inbound(self) -> None:
        """Handle incoming messages for at most INBOUND_BUDGET_S, so that a flood cannot hold the physics up."""
        inbound = self._inbound
        t_end = time.perf_counter() + INBOUND_BUDGET_S
        while time.perf_counter() < t_end:
            try:
                msg = inbound.popleft()
            except IndexError:
                return
            try:
                handle_message(self, msg)
            except Exception as exc:  # malformed or unexpected: refuse, never crash
                self.handler_errors += 1
                self.statustext(f"rejected {msg.get_type()}: {exc!r}", SEV_ERROR, key="handler:" + msg.get_type())

    # -- one control tick ---------------------------------------------------------------
    def _tick(self) -> None:
        """In the air, the firmware flies the tick through ``drive_tick`` (app/control/tick_driver.py)
        on the simulator behind this frame's mixer (``FramePlant``), guidance and the camera seeing the
        measurement first; the alert episodes its faults open go out as STATUSTEXT. On the ground the
        motors idle (armed) or stand."""
        sim, fc = self.sim, self.fc
        t = self.t_s
        if self.armed and self.flying:
            alerts = self.vehicle.alerts
            drive_tick(self._plant, fc, self.dt_s, alerts, recorder=self._guide)
            for episode in alerts.take():
                text = alert_text(episode)
                self.statustext(text, SEV_CRITICAL, key="fc:" + text[:20])
        else:
            self.measurement = sim.measure()
            idle = IDLE_THRUST_FRACTION * self.t_max_n if self.armed else 0.0
            self._plant.step((idle, idle, idle, idle))
        on_ground = self.ground.apply(sim)
        self.ticks += 1
        if on_ground or not self.flying:
            self.disturbance = (0.0, 0.0, 0.0)  # the ground reacts; nothing to estimate
        else:
            self.disturbance = true_disturbance(sim.truth, fc.model.inertia_kg_m2)
        if fc.gains is not self.gains:  # the firmware changed a gain itself (fault fallback)
            changed = [p for p in PARAM_SPECS if fc.gains[p.name] != self.gains[p.name]]
            self.gains = fc.gains
            self.queue_out([param_value_message(p, self.gains) for p in changed])
        if self.ticks % 10 == 0:
            self._supervise(t, on_ground)
            batch = self.param_list.take_batch()  # the parameter list, PARAMS_PER_10MS at a time
            if batch:
                self.queue_out([param_value_message(p, self.gains) for p in batch])

    def _guide(self, m: Measurement) -> None:
        """The tick's measurement, before the firmware sees it: the mode's setpoint (``guidance``) and
        the distance-triggered camera."""
        self.measurement = m
        guide(self, m)
        self.mission.camera_tick(self, m)

    def _supervise(self, t: float, on_ground: bool) -> None:
        """10 ms housekeeping: land detector, failsafes, battery, auto-disarm."""
        dt = 10 * self.dt_s
        self._discharge_battery(dt)
        now = time.monotonic()
        if self.flying:
            # land detector: the share of recent samples resting on the ground (τ = 0.5 s). Touching
            # down, the attitude loop and observer fight the ground, so contact flickers; descending,
            # 40 % contact is a landing, otherwise 80 %.
            self.contact += (float(on_ground) - self.contact) * dt / 0.5
            descending = self.mode == px4.MODE_LAND or (self.mode == px4.MODE_RTL and self.rtl_phase == "descend")
            if self.mode != px4.MODE_TAKEOFF and not self.mission.taking_off(self) and t - self.arm_time_s > 2.0 \
                    and self.contact > (0.4 if descending else 0.8):
                self._landed_now(t)
        elif self.armed:
            if self.landed_since_s is not None and t - self.landed_since_s >= AUTO_DISARM_LAND_S:
                self.disarm("auto-disarmed after landing")
            elif self.landed_since_s is None and t - self.arm_time_s >= AUTO_DISARM_PREFLIGHT_S:
                self.disarm(f"auto-disarmed: no takeoff within {AUTO_DISARM_PREFLIGHT_S:g} s")
        check_link_losses(self, now)
        self.mission.supervise(self, now)
        self._send_late(now)

    def _discharge_battery(self, dt: float) -> None:
        warning = self.battery.discharge(self.sim.motor_thrust_n, dt)
        soc = self.battery.soc
        if warning == "critical":
            if self.flying and self.mode != px4.MODE_LAND:
                self.set_mode(px4.MODE_LAND, announce=False)
                self.statustext(f"battery critical ({soc * 100:.0f} %): landing", SEV_CRITICAL, force=True)
            else:
                self.statustext(f"battery critical ({soc * 100:.0f} %)", SEV_CRITICAL, force=True)
        elif warning == "low":
            self.statustext(f"low battery: {soc * 100:.0f} % remaining", SEV_WARNING, force=True)
