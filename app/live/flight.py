"""The real-time loop on the built-in simulator: the vehicle's tick (app/control/tick_driver.py; the
live survey's hooks while one flies, an injected sensor fault as the measurement override) at a
fixed rate in its own thread, publishing an immutable Snapshot (app/live/sim_snapshot.py) with the
alert episodes the controller's faults opened (app/live/alerts.py). Commands from the API or the
3D view are queued and applied by the loop between ticks (the only place gains change), then a
snapshot is published and the caller waits for it: ``snapshot()`` after a command shows it.
Nothing here blocks on network, browser or disk."""
from __future__ import annotations

import collections
import dataclasses
import logging
import os
import queue
import threading
import time
from typing import Callable, Mapping

from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.faults import LIVE, Fault
from app.control.firmware import FlightController, Setpoint
from app.control.gain_change import GainChangeGovernor, note_outcome
from app.control.params import DEFAULT_OBSERVER, Gains, default_gains, updated_gains
from app.live.alerts import LiveAlerts
from app.live.baseline import Baseline
from app.live.sensor_drill import FAULT_FIELDS, SensorFaultDrill
from app.live.sim_mission import LiveSurveyCommands
from app.live.sim_snapshot import flight_snapshot, starting_snapshot
from app.live.snapshot import Snapshot
from app.live.source import SourceUnavailable, WindSettings
from app.live.speedup import SPEEDUP
from app.vehicles.sim_vehicle import SimVehicle

log = logging.getLogger(__name__)

MAX_CATCH_UP_S = 0.1  # real seconds: further behind than this, the loop slips time instead of racing
MAX_BUSY_S, BUSY_REST_S = 0.05, 0.001  # behind this long without a sleep (a speedup the box cannot keep up
# with), the loop rests BUSY_REST_S anyway: under the real-time policy it never keeps a core from the rest
STARTING_REASON = "compiling the flight code, first start only (up to a minute)"
COMMAND_TIMEOUT_S = 2.0
__all__ = ["FAULT_FIELDS", "LoopConfig", "SimFlightLoop"]


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    rate_hz: float = 1000.0
    publish_hz: float = 100.0
    observer: str = DEFAULT_OBSERVER
    hover_altitude_m: float = 10.0
    wind: WindConfig = dataclasses.field(default_factory=WindConfig)
    seed: int = 0
    plant: PlantMismatch = dataclasses.field(default_factory=PlantMismatch)  # the airframe as flown (--plant-*)
    speedup: float = 1.0  # simulated seconds per real second at start (SPEEDUP; set_speedup changes it)
    gain_changes: tuple[tuple[str, float], ...] = ()  # over the default gains at start (serve --gains FILE)
    baseline: Baseline = dataclasses.field(default_factory=Baseline)  # the PID side's own gains (app/live/baseline.py)

    def __post_init__(self) -> None:
        SPEEDUP.check(self.speedup)


class SimFlightLoop(LiveSurveyCommands, SensorFaultDrill):
    """A FlightSource running the in-process simulator in real time, or ``speedup`` times faster.

    Before it flies, the loop thread warms the compiled flight code up on a spare vehicle (the
    first start compiles it: tens of seconds; later starts load numba's cache). Until then the
    snapshot says ``status="starting"`` with the reason, and commands wait up to
    COMMAND_TIMEOUT_S for it, then are refused with that reason (SourceUnavailable).
    ``build_now=False`` also leaves building the vehicle to the loop thread, so a server answers
    at once on a first start (``gustguard serve``)."""

    source = "sim"

    def __init__(self, config: LoopConfig | None = None, gains: Gains | None = None, *,
                 build_now: bool = True) -> None:
        self.config = config or LoopConfig()
        start = updated_gains(gains or default_gains(), dict(self.config.gain_changes))
        self._sides = {False: dict(self.config.baseline.gains)}  # each side's values of the baseline's gains
        if not start["comp_en"]:
            start = updated_gains(start, self._sides[False])
        self._start_gains = start  # until a vehicle is built: then its controller's are the gains
        self._wind = self.config.wind
        self._speedup = self.config.speedup
        self._ready = threading.Event()  # the flight code is warm: the loop flies
        self.ready_hooks: list[Callable[[], None]] = []  # run in the loop thread once it is ready
        self._real_s = 0.0  # real seconds flown (not paused) since the start or the last reset
        self.vehicle: SimVehicle | None = None
        if build_now:
            self.vehicle = self._build_vehicle()
        self._commands: queue.Queue = queue.Queue()
        self._governor = GainChangeGovernor()  # how often gain changes reach the firmware
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._paused = False
        self._alerts = LiveAlerts()
        # ~2 real seconds of tick times at the fastest pace (the rates are measured over them)
        self._tick_times = collections.deque(maxlen=int(self.config.rate_hz * SPEEDUP.max * 2))
        self.lateness_s: collections.deque[float] = collections.deque(maxlen=20000)  # per tick, for benchmarks
        self.ticks = 0
        self.overruns = 0
        self.scheduling: list[str] = []  # how its process schedules it, beyond the server's (LoopTiming)
        self.process_id = os.getpid()  # the process it flies in: this one
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._fault: tuple[str, float, int] | None = None  # test hook: (measurement field, value, ticks left)
        self._mission = None  # app.survey.live_mission.LiveMission: the live survey, the latest one flown
        self._mission_ground = None  # (key, terrain, check points) of the latest mission's plan
        self._snapshot = self._make_snapshot(0.0) if self.vehicle is not None else self._starting_snapshot()

    # -- construction -------------------------------------------------------
    def _build_vehicle(self) -> SimVehicle:
        alt = self.config.hover_altitude_m
        sim_config = SimConfig(wind=self._wind, rate_hz=self.config.rate_hz, start_position_ned_m=(0.0, 0.0, -alt),
                               seed=self.config.seed, plant=self.config.plant)
        fc = FlightController(gains=self.gains, observer=self.config.observer)
        fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -alt))
        return SimVehicle(sim_config, fc, episodes=LIVE)

    # -- FlightSource -------------------------------------------------------
    def start(self) -> None:
        if self._thread is not None:
            return
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="gustguard-loop", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None

    def snapshot(self) -> Snapshot:
        return self._snapshot

    def add_listener(self, callback: Callable[[Snapshot], None]) -> None:
        """Called from the loop thread at publish rate and after each command; it must return quickly (a queue
        put: the flight recorder listens; ``SnapshotListeners``, app/live/source.py)."""
        self._listeners.append(callback)

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        """Apply ``changes`` and return the gains in force; paced by the GainChangeGovernor: a
        change within GAIN_CHANGE_INTERVAL_S (simulated) of the last one waits for its turn,
        merged with any others waiting (``gain_change.take_outcome()`` says which)."""
        updated_gains(self.gains, changes)  # ParamError before anything changes
        t0 = time.monotonic()
        box: list = []

        def offer() -> None:
            idle = self._paused or self._thread is None or not self._thread.is_alive()
            kind, batch = ("applied", None) if idle else self._governor.offer(changes, self.vehicle.sim.t_s)
            if batch is None:
                self._apply_gains(updated_gains(self.gains, changes))
            box.append((kind, batch))
        self._call(offer)
        kind, batch = box[0]
        if batch is not None:
            if not batch.done.wait(COMMAND_TIMEOUT_S):
                raise TimeoutError("the flight loop did not apply the gain change in time")
            if batch.error is not None:
                raise batch.error
        note_outcome(kind, time.monotonic() - t0)
        return self.gains

    def set_compensation(self, enabled: bool) -> bool:
        self.set_gains({"comp_en": 1.0 if enabled else 0.0})
        return bool(self.gains["comp_en"])

    def set_wind(self, wind: WindSettings) -> None:
        config = WindConfig(model=wind.model, speed_m_s=wind.speed_m_s, gust_m_s=wind.gust_m_s,
                            from_deg=wind.from_deg, seed=self._wind.seed)  # ValueError on bad values

        def apply() -> None:
            self._wind = config
            self.vehicle.sim.set_wind(config)
        self._call(apply)

    def reset(self) -> None:
        def apply() -> None:
            self.vehicle = self._build_vehicle()
            self._governor.restart()
            self._real_s = 0.0
            self._alerts.clear()
            self._fault = None
            if self._mission is not None:  # a reset ends a mission
                self._mission.ended_by_reset()
        self._call(apply)

    def set_paused(self, paused: bool) -> None:
        def apply() -> None:
            self._paused = bool(paused)
        self._call(apply)

    def set_speedup(self, speedup: float) -> float:
        """Fly ``speedup`` simulated seconds per real second from now on (ValueError outside
        SPEEDUP). The control rate in simulated time stays ``rate_hz``; the loop re-bases its
        schedule, so its lateness is measured against the new pace."""
        self._speedup = SPEEDUP.check(speedup)  # one float: the loop reads it each iteration
        if self._thread is not None and self._thread.is_alive() and self._ready.is_set():
            self._call(lambda: None)  # returns once a snapshot with the new pace is published
        elif not (self._thread is not None and self._thread.is_alive()):
            self._snapshot = self._make_snapshot(self._snapshot.loop_hz) if self.vehicle is not None \
                else self._starting_snapshot()
        return self._speedup

    @property
    def speedup(self) -> float:
        return self._speedup

    @property
    def ready(self) -> bool:
        """The flight code is warm and the loop flies (or will, once started)."""
        return self._ready.is_set()

    @property
    def gains(self) -> Gains:
        """The gains in force: the controller's (the one owner; a fault turns its switches off)."""
        return self._start_gains if self.vehicle is None else self.vehicle.fc.gains

    # -- inside the loop thread ----------------------------------------------
    def _apply_due_gains(self) -> None:
        """The waiting (merged) gain change, if its turn has come (GainChangeGovernor)."""
        if self._paused:  # frozen time: nothing flies until it resumes, the change applies now
            batch, self._governor.batch = self._governor.batch, None
        else:
            batch = self._governor.due(self.vehicle.sim.t_s)
        if batch is None:
            return
        try:
            self._apply_gains(updated_gains(self.gains, batch.changes))
        except Exception as exc:  # the merged set refused (handed to every caller it holds)
            batch.error = exc
        finally:
            self._publish(self._snapshot.loop_hz)  # what the callers then read
            batch.done.set()

    @property
    def baseline(self) -> Baseline:
        return self.config.baseline

    def _apply_gains(self, new: Gains, before: Gains | None = None) -> None:
        """``new`` to the controller; a compensation switch (from ``before``, default the gains in
        force) swaps the baseline's gains for the other side's (app/live/baseline.py)."""
        new = self.config.baseline.switched(before or self.gains, new, self._sides)
        self.vehicle.fc.set_gains(new)

    def _call(self, fn: Callable[[], None]) -> None:
        """Run fn in the loop thread between ticks and wait for it (directly if the loop is not running)."""
        if self._thread is None or not self._thread.is_alive():
            if self.vehicle is None:
                self.vehicle = self._build_vehicle()
            fn()
            self._snapshot = self._make_snapshot(self._snapshot.loop_hz)
            return
        if not self._ready.wait(COMMAND_TIMEOUT_S):
            raise SourceUnavailable(f"the flight loop is starting: {STARTING_REASON}; try again when it flies")
        done = threading.Event()
        box: list[BaseException] = []

        def run() -> None:
            try:
                fn()
                self._publish(self._snapshot.loop_hz)  # the caller's answer shows it
            except BaseException as exc:  # handed back to the caller
                box.append(exc)
            finally:
                done.set()
        self._commands.put(run)
        if not done.wait(COMMAND_TIMEOUT_S):
            raise TimeoutError("the flight loop did not apply the command in time")
        if box:
            raise box[0]

    def _drain_commands(self) -> None:
        while True:
            try:
                fn = self._commands.get_nowait()
            except queue.Empty:
                return
            fn()

    def _warm_up(self) -> None:
        """Build the vehicle, then run every compiled path the loop and its commands use (a tick, the
        snapshot's reads, a gain change) on a spare one: the first real tick never waits for numba."""
        if self.vehicle is None:
            self.vehicle = self._build_vehicle()
        spare = self._build_vehicle()
        for _ in range(3):
            spare.tick()
        spare.true_disturbance()
        spare.fc.wind_estimate()
        g = self.gains
        spare.fc.set_gains(updated_gains(g, {"obs_h": g["obs_h"] * 1.01, "obs_hp": g["obs_hp"] * 1.01}))
        spare.tick()

    def _run(self) -> None:
        if not self._ready.is_set():
            try:
                self._warm_up()
            except Exception:  # flying will show it again; the loop still tries
                log.exception("warming the flight code up failed")
            self._ready.set()
            self._snapshot = self._make_snapshot(0.0)
            for hook in self.ready_hooks:
                try:
                    hook()
                except Exception:
                    log.exception("a loop-ready hook failed")
        rate = self.config.rate_hz
        publish_every = max(1, int(round(rate / self.config.publish_hz)))  # in simulated time
        speedup = self._speedup
        t0 = last_wall = rested = time.perf_counter()  # the schedule: tick k0 + j is due at t0 + j·dt/speedup
        k = k0 = 0  # ticks scheduled since the start; since the schedule's base
        while not self._stop.is_set():
            self._drain_commands()
            if self._governor.batch is not None:
                self._apply_due_gains()
            now = time.perf_counter()
            if not self._paused:
                self._real_s += now - last_wall
            last_wall = now
            if self._speedup != speedup:  # a new pace: re-base the schedule here
                speedup, t0, k0 = self._speedup, now, k
            pace_hz = rate * speedup  # ticks per real second
            due = int((now - t0) * pace_hz) - (k - k0)
            if due > MAX_CATCH_UP_S * pace_hz:  # far behind (paused debugger, starved CPU): slip
                self.overruns += due
                k += due
                due = 0
            for _ in range(due):
                if not self._paused:
                    try:
                        self._tick()
                    except Exception as exc:  # the loop never dies: report, rebuild, go on
                        self._alerts.add_text(self.vehicle.sim.t_s, f"simulation error: {exc!r}; vehicle reset")
                        self.vehicle = self._build_vehicle()
                        if self._mission is not None:
                            self._mission.ended_by_reset()
                    self._collect_alerts()
                k += 1
                self.ticks += 1
                done_at = time.perf_counter()
                self.lateness_s.append(done_at - (t0 + (k - k0) / pace_hz))
                self._tick_times.append(done_at)
                if k % publish_every == 0:
                    self._publish()
                if time.perf_counter() - rested > MAX_BUSY_S:
                    break  # the rest are still due: after the rest below
            sleep = t0 + (k - k0 + 1) / pace_hz - time.perf_counter()
            if sleep <= 0 and time.perf_counter() - rested > MAX_BUSY_S:
                sleep = BUSY_REST_S
            if sleep > 0:
                time.sleep(min(sleep, 0.002))
                rested = time.perf_counter()

    def _tick(self) -> None:
        """One tick of the vehicle (app/control/tick_driver.py): the live survey's hooks while it
        steers, the injected sensor fault's measurement while one lasts."""
        override = None if self._fault is None else self._faulty_measurement
        mission = self._mission
        if mission is not None and mission.steering:
            mission.tick(self.vehicle, override)
        else:
            self.vehicle.tick(override=override)

    def _collect_alerts(self) -> None:
        """The alert episodes the tick opened, into the operator's list; a fault that turned the
        compensation off hands the baseline its side's gains."""
        episodes = self.vehicle.alerts.take()
        if episodes and self._alerts.add(episodes) & Fault.ATT_COMP_OFF and self.config.baseline.gains:
            fc = self.vehicle.fc
            self._apply_gains(fc.gains, before={**fc.gains, "comp_en": 1.0})

    def _ticks_per_real_s(self) -> float:
        """Over the last ~2 real seconds at the asked pace."""
        tt = self._tick_times
        n = min(len(tt), max(2, int(self.config.rate_hz * self._speedup * 2)))
        if n < 2:
            return 0.0
        span = tt[-1] - tt[-n]
        return (n - 1) / span if span > 0 else 0.0

    def _measured_rate_hz(self) -> float:
        """The loop's rate at the asked pace: ticks per real second ÷ speedup, so ``rate_hz``
        whenever the loop keeps up, at 1× or faster (below it: the simulation lags the pace)."""
        return self._ticks_per_real_s() / self._speedup

    def _publish(self, loop_hz: float | None = None) -> None:
        """Each period, and at once after a command (the recorder then holds all an operator was shown)."""
        snap = self._make_snapshot(self._measured_rate_hz() if loop_hz is None else loop_hz)
        self._snapshot = snap
        for cb in self._listeners:
            try:
                cb(snap)
            except Exception:  # a consumer must never take the loop down
                pass

    def _make_snapshot(self, loop_hz: float) -> Snapshot:
        return flight_snapshot(self, loop_hz)

    def _starting_snapshot(self) -> Snapshot:
        return starting_snapshot(self, STARTING_REASON)
