"""The real-time loop on the built-in simulator: measure → observe → control → physics at a
fixed rate in its own thread, publishing an immutable Snapshot.

Commands from the API or the 3D view are queued and applied by the loop between ticks
(the only place gains change); the caller waits until they are applied, so the answer it
returns is the state the loop really has. Nothing here blocks on network, browser or disk.
"""
from __future__ import annotations

import collections
import dataclasses
import logging
import queue
import threading
import time
from typing import Callable, Mapping

from sim.plant_mismatch import PlantMismatch
from sim.simulator import SimConfig
from sim.wind import WindConfig

from app.control.firmware import FlightController, Setpoint
from app.control.gain_change import GainChangeGovernor, note_outcome
from app.control.params import DEFAULT_OBSERVER, Gains, default_gains, updated_gains
from app.live.baseline import Baseline
from app.live.snapshot import Snapshot, WindEstimateInfo, WindInfo
from app.live.source import SourceUnavailable, WindSettings
from app.live.speedup import SPEEDUP
from app.survey.live_status import END_ACTIONS, MissionBusy, MissionPhoto, MissionStatus
from app.vehicles.sim_vehicle import SimVehicle

log = logging.getLogger(__name__)

MAX_CATCH_UP_S = 0.1  # real seconds: further behind than this, the loop slips time instead of racing
STARTING_REASON = "compiling the flight code, first start only (up to a minute)"
COMMAND_TIMEOUT_S = 2.0
ALERT_EPISODE_S = 1.0  # the same fault again within this (simulated) time is the same episode: one alert
FAULT_FIELDS = ("roll_rad", "pitch_rad", "yaw_rad", "rate_p_rad_s", "rate_q_rad_s", "rate_r_rad_s",
                "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")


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


class SimFlightLoop:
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
        self._gains = updated_gains(gains or default_gains(), dict(self.config.gain_changes))
        self._sides = {False: dict(self.config.baseline.gains)}  # each side's values of the baseline's gains
        if not self._gains["comp_en"]:
            self._gains = updated_gains(self._gains, self._sides[False])
        self._wind = self.config.wind
        self._speedup = self.config.speedup
        self._ready = threading.Event()  # the flight code is warm: the loop flies
        self.ready_hooks: list[Callable[[], None]] = []  # run in the loop thread once it is ready
        self._real_s = 0.0  # real seconds flown (not paused) since the start or the last reset
        self.vehicle = self._build_vehicle() if build_now else None
        self._commands: queue.Queue = queue.Queue()
        self._governor = GainChangeGovernor()  # how often gain changes reach the firmware
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._paused = False
        self._alerts: collections.deque[str] = collections.deque(maxlen=20)
        # ~2 real seconds of tick times at the fastest pace (the rates are measured over them)
        self._tick_times = collections.deque(maxlen=int(self.config.rate_hz * SPEEDUP.max * 2))
        self.lateness_s: collections.deque[float] = collections.deque(maxlen=20000)  # per tick, for benchmarks
        self.ticks = 0
        self.overruns = 0
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._fault: tuple[str, float, int] | None = None  # test hook: (measurement field, value, ticks left)
        self._last_alert: tuple[str, float] | None = None  # (fault text, sim time last seen)
        self._mission = None  # app.survey.live_mission.LiveMission: the live survey, the latest one flown
        self._mission_ground = None  # (key, terrain, check points) of the latest mission's plan
        self._snapshot = self._make_snapshot(0.0) if self.vehicle is not None else self._starting_snapshot()

    # -- construction -------------------------------------------------------
    def _build_vehicle(self) -> SimVehicle:
        alt = self.config.hover_altitude_m
        sim_config = SimConfig(wind=self._wind, rate_hz=self.config.rate_hz, start_position_ned_m=(0.0, 0.0, -alt),
                               seed=self.config.seed, plant=self.config.plant)
        fc = FlightController(gains=self._gains, observer=self.config.observer)
        fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -alt))
        return SimVehicle(sim_config, fc)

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
        """Called from the loop thread at publish rate; it must return quickly (e.g. a recorder queue put)."""
        self._listeners.append(callback)

    def set_gains(self, changes: Mapping[str, object]) -> Gains:
        """Apply ``changes`` and return the gains in force; paced by the GainChangeGovernor: a
        change within GAIN_CHANGE_INTERVAL_S (simulated) of the last one waits for its turn,
        merged with any others waiting (``gain_change.take_outcome()`` says which)."""
        updated_gains(self._gains, changes)  # ParamError before anything changes
        t0 = time.monotonic()
        box: list = []

        def offer() -> None:
            idle = self._paused or self._thread is None or not self._thread.is_alive()
            kind, batch = ("applied", None) if idle else self._governor.offer(changes, self.vehicle.sim.t_s)
            if batch is None:
                self._apply_gains(updated_gains(self._gains, changes))
            box.append((kind, batch))
        self._call(offer)
        kind, batch = box[0]
        if batch is not None:
            if not batch.done.wait(COMMAND_TIMEOUT_S):
                raise TimeoutError("the flight loop did not apply the gain change in time")
            if batch.error is not None:
                raise batch.error
        note_outcome(kind, time.monotonic() - t0)
        return self._gains

    def set_compensation(self, enabled: bool) -> bool:
        self.set_gains({"comp_en": 1.0 if enabled else 0.0})
        return bool(self._gains["comp_en"])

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
            self._last_alert = None
            self._fault = None
            if self._mission is not None:  # a reset ends a mission
                self._mission.ended_by_reset()
        self._call(apply)

    # -- the live survey (app/survey/live_mission.py) -----------------------------------
    def start_mission(self, plan, end_action: str = "hold", config=None) -> MissionStatus:
        """Fly ``plan`` (a SurveyPlan) from where the vehicle holds now; ``config`` the
        ``SurveyConfig`` it was planned from (shutter lag, seed, pixel noise, check points;
        default: SurveyConfig's defaults). The flight's wind and gains stay the dashboard's.
        MissionBusy while one flies."""
        from app.survey.live_mission import LiveMission
        from app.survey.run import SurveyConfig, survey_terrain
        from app.survey.triangulate import check_points
        if end_action not in END_ACTIONS:
            raise ValueError(f"end_action must be one of {', '.join(END_ACTIONS)}, got {end_action!r}")
        if self._mission is not None and self._mission.state == "flying":
            raise MissionBusy("a survey is being flown; abort it first")
        config = config or SurveyConfig()
        key = (config.seed, config.check_points, plan.area, plan.footprint_across_m, plan.footprint_along_m)
        if self._mission_ground is None or self._mission_ground[0] != key:  # the demo repeats its plan
            terrain = survey_terrain(config, plan)  # outside the loop thread: ~0.7 s
            checks = check_points(terrain, plan.area, n=config.check_points, seed=config.seed)
            self._mission_ground = (key, terrain, checks)
        _key, terrain, checks = self._mission_ground

        def apply() -> None:
            if self._mission is not None and self._mission.state == "flying":
                raise MissionBusy("a survey is being flown; abort it first")
            sp = self.vehicle.fc.setpoint  # from where it holds: no jump of the reference
            self._mission = LiveMission(config, plan, end_action, tuple(sp.position_ned_m), sp.yaw_rad,
                                        self.vehicle.dt_s, terrain, checks)
        self._call(apply)
        return self._mission.status()

    def abort_mission(self) -> MissionStatus:
        """Hold where it is; a mission that is not flying is left as it is."""
        def apply() -> None:
            if self._mission is not None:
                self._mission.abort(self.vehicle)
        self._call(apply)
        return self.mission_status()

    def mission_photos(self, since_index: int = 0) -> list[MissionPhoto]:
        m = self._mission
        return [] if m is None else m.photos_since(since_index)

    def mission_status(self) -> MissionStatus:
        m = self._mission
        return MissionStatus() if m is None else m.status()

    def mission_detail(self) -> dict:
        """Beyond the status: the per-line summary, the quality report once done (None before),
        the mission time flown and the time the trajectory takes (approach, settle, lines with their
        run-ins, turns: the plan's ``flight_time_s`` from here)."""
        m = self._mission
        if m is None:
            return {"lines_summary": [], "report": None, "elapsed_s": None, "planned_time_s": None}
        return {"lines_summary": m.lines_summary(), "report": m.report() if m.state == "done" else None,
                "elapsed_s": m.elapsed_s(), "planned_time_s": m.planned_time_s}

    @property
    def live_mission(self):
        """The LiveMission flown last (None: never): its plan, track, photos, summary, report."""
        return self._mission

    def inject_sensor_fault(self, field: str, value: float, duration_s: float = 0.05) -> None:
        """Test/drill hook: replace one measurement field (e.g. ``roll_rad``) with ``value`` (NaN,
        inf, absurd) for ``duration_s`` of simulated time, as a broken sensor would. The
        firmware's own fault handling does the rest (baseline control, estimator reset, alert)."""
        if field not in FAULT_FIELDS:
            raise ValueError(f"unknown sensor field {field!r}; one of {', '.join(FAULT_FIELDS)}")
        if not 0.0 < duration_s <= 10.0:
            raise ValueError(f"duration_s must be in (0, 10], got {duration_s!r}")
        ticks = max(1, int(round(duration_s * self.config.rate_hz)))

        def apply() -> None:
            self._fault = (field, float(value), ticks)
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
        if not (self._thread is not None and self._thread.is_alive()):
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
        return self._gains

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
            self._apply_gains(updated_gains(self._gains, batch.changes))
        except Exception as exc:  # the merged set refused (handed to every caller it holds)
            batch.error = exc
        finally:
            batch.done.set()

    @property
    def baseline(self) -> Baseline:
        return self.config.baseline

    def _apply_gains(self, new: Gains) -> None:
        new = self.config.baseline.switched(self._gains, new, self._sides)  # a switch swaps the sides' gains
        self.vehicle.fc.set_gains(new)
        self._gains = new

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
        """Build the vehicle if it is not yet, and run every compiled path the loop and its
        commands use once on a spare vehicle (a tick, the snapshot's reads, a gain change), so
        the first real tick and the first command do not stall on numba compiling or loading."""
        if self.vehicle is None:
            self.vehicle = self._build_vehicle()
        spare = self._build_vehicle()
        for _ in range(3):
            spare.tick()
        spare.true_disturbance()
        spare.fc.wind_estimate()
        g = self._gains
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
        dt = 1.0 / rate
        publish_every = max(1, int(round(rate / self.config.publish_hz)))  # in simulated time
        speedup = self._speedup
        t0 = last_wall = time.perf_counter()  # the schedule: tick k0 + j is due at t0 + j·dt/speedup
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
                        mission = self._mission
                        if self._fault is None and mission is not None and mission.steering:
                            mission.tick(self.vehicle)
                        elif self._fault is None:
                            self.vehicle.tick()
                        else:
                            self._faulty_tick()
                    except Exception as exc:  # the loop never dies: report, rebuild, go on
                        self._alert(f"simulation error: {exc!r}; vehicle reset")
                        self.vehicle = self._build_vehicle()
                        if self._mission is not None:
                            self._mission.ended_by_reset()
                    self._collect_alerts()
                k += 1
                self.ticks += 1
                late = time.perf_counter() - (t0 + (k - k0) / pace_hz)
                self.lateness_s.append(late)
                self._tick_times.append(time.perf_counter())
                if k % publish_every == 0:
                    self._publish()
            sleep = t0 + (k - k0 + 1) / pace_hz - time.perf_counter()
            if sleep > 0:
                time.sleep(min(sleep, 0.002))

    def _faulty_tick(self) -> None:
        """SimVehicle.tick with one measurement field overridden (inject_sensor_fault)."""
        field, value, left = self._fault
        v = self.vehicle
        m = v.sim.measure()._replace(**{field: value})
        v.measurement = m
        v.sim.step(v.fc.update(m, v.dt_s))
        self._fault = (field, value, left - 1) if left > 1 else None

    def _collect_alerts(self) -> None:
        fc = self.vehicle.fc
        if fc.alerts:
            switched_off = (fc.gains["comp_en"] != self._gains["comp_en"]
                            or fc.gains.get("comp_pos") != self._gains.get("comp_pos"))
            for text in fc.alerts:
                self._alert(text, new_episode=switched_off)
            fc.alerts.clear()
            if self.config.baseline.gains and fc.gains["comp_en"] != self._gains["comp_en"]:
                self._apply_gains(fc.gains)  # a fault turned compensation off: the baseline's gains
            self._gains = fc.gains  # a fault may have turned compensation off

    def _alert(self, text: str, new_episode: bool = False) -> None:
        """Keep one alert per fault episode (a fault that persists is reported on every tick by
        the firmware), stamped with the simulated time it began. ``new_episode``: the fault
        changed something (turned compensation off again after the operator turned it back
        on), which is always news, however soon after the last alert."""
        t = self.vehicle.sim.t_s
        last = self._last_alert
        if new_episode:
            last = None
        if last is not None and (last[0].startswith(text) or text.startswith(last[0])) and t - last[1] < ALERT_EPISODE_S:
            self._last_alert = (last[0], t)
            return
        self._last_alert = (text, t)
        self._alerts.append(f"t={t:.2f} s: {text}")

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

    def _publish(self) -> None:
        snap = self._make_snapshot(self._measured_rate_hz())
        self._snapshot = snap
        for cb in self._listeners:
            try:
                cb(snap)
            except Exception:  # a consumer must never take the loop down
                pass

    def _make_snapshot(self, loop_hz: float) -> Snapshot:
        v = self.vehicle
        fc, sim, m = v.fc, v.sim, v.measurement
        w = self._wind
        west = fc.wind_estimate()
        return Snapshot(
            t_s=sim.t_s,
            source=self.source,
            loop_hz=loop_hz,
            paused=self._paused,
            compensation=fc.compensation,
            compensation_settling=fc.compensation_settling,
            gains=dict(self._gains),
            attitude_rad=(m.roll_rad, m.pitch_rad, m.yaw_rad),
            attitude_ref_rad=tuple(fc.eta_ref),
            q_wxyz=tuple(float(x) for x in sim.state[6:10]),
            position_ned_m=(m.pos_n_m, m.pos_e_m, m.pos_d_m),
            setpoint_ned_m=fc.setpoint.position_ned_m,
            true_position_ned_m=tuple(float(x) for x in sim.state[0:3]),
            velocity_ned_m_s=(m.vel_n_m_s, m.vel_e_m_s, m.vel_d_m_s),
            disturbance=v.true_disturbance() if sim.t_s > 0 else (0.0, 0.0, 0.0),
            estimate=tuple(fc.estimate),
            estimate_origin="onboard",
            wind=WindInfo(model=w.model, speed_m_s=w.speed_m_s, gust_m_s=w.gust_m_s, from_deg=w.from_deg,
                          true_ned_m_s=tuple(sim.wind_ned_m_s)),
            motor_thrust_n=tuple(float(x) for x in sim.motor_thrust_n),
            armed=True,
            mode="POSITION",
            alerts=tuple(self._alerts),
            link=None,
            position_compensation=fc.position_compensation,
            wind_estimate=WindEstimateInfo(speed_m_s=west.speed_m_s, from_deg=west.from_deg, valid=west.valid),
            mission=None if self._mission is None else self._mission.status(),
            speedup=self._speedup,
            achieved_speedup=self._ticks_per_real_s() / self.config.rate_hz if loop_hz > 0 else 0.0,
            real_time_s=self._real_s,
        )

    def _starting_snapshot(self) -> Snapshot:
        """What is known before the vehicle flies: the settings, the hold point, why it waits."""
        alt = self.config.hover_altitude_m
        w = self._wind
        return Snapshot(source=self.source, gains=dict(self._gains), compensation=bool(self._gains["comp_en"]),
                        position_compensation=bool(self._gains.get("comp_pos", 0.0)),
                        position_ned_m=(0.0, 0.0, -alt), setpoint_ned_m=(0.0, 0.0, -alt),
                        true_position_ned_m=(0.0, 0.0, -alt),
                        wind=WindInfo(model=w.model, speed_m_s=w.speed_m_s, gust_m_s=w.gust_m_s, from_deg=w.from_deg),
                        mode="STARTING", status="starting", starting_reason=STARTING_REASON, speedup=self._speedup)


