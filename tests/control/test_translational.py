"""The translational observer (p̈ = a + δ_p per NED axis), position compensation and the wind estimate.

Closed-loop throughout: a point mass under a PD position loop for the observer alone, the full
simulator (its own drag, motor lag and nav error) for the compensated flight and the wind reading.
"""
import math

import pytest

from app.control.firmware import FlightController, Setpoint
from app.control.params import OBS_C_MAX, OBS_HP_MAX, OBS_HP_MIN, ParamError, default_gains, updated_gains
from app.control.translational import TranslationalObserver, applied_specific_force
from app.headless.fly import FlyConfig
from app.vehicles.sim_vehicle import SimVehicle


def point_mass(kind, h, c, disturbance, seconds=8.0, dt=1e-3, compensate=True):
    """p̈ = a + δ on three axes, a = PD − δ̂; [(t, δ, δ̂, p)] or FloatingPointError on divergence."""
    obs = TranslationalObserver(kind, h, c)
    p, v = [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]
    obs.reset(p, v)
    est, out = (0.0, 0.0, 0.0), []
    for k in range(int(seconds / dt)):
        t = k * dt
        d = disturbance(t)
        a = [-1.0 * p[i] - 1.8 * v[i] - (est[i] if compensate else 0.0) for i in range(3)]
        est = obs.update(p, v, a, dt)
        if not all(math.isfinite(x) and abs(x) < 1e3 for x in est):
            raise FloatingPointError(f"diverged at t = {t:.2f} s")
        for i in range(3):
            v[i] += dt * (a[i] + d[i])
            p[i] += dt * v[i]
        out.append((t, d, est, tuple(p)))
    return out


def gusts(t):
    """A wind-like force per unit mass (m/s²): a mean and a few slow sines on each axis."""
    return (0.8 + 0.5 * math.sin(0.9 * t + 0.3) + 0.3 * math.sin(2.1 * t),
            -0.4 + 0.4 * math.sin(1.3 * t + 1.0), 0.2 * math.sin(0.7 * t))


def worst_error(out, after_s):
    return max(max(abs(e[i] - d[i]) for i in range(3)) for t, d, e, _ in out if t > after_s)


@pytest.mark.parametrize("kind", ["dhgo", "dhgo-sat", "eso"])
def test_converges_on_a_constant_force(kind):
    out = point_mass(kind, 5.0, 1.0, lambda t: (0.6, -0.35, 0.25), seconds=6.0)
    assert worst_error(out, 4.0) < 0.03  # 5 % of the largest component (the DHGO's sign() chatters)
    assert max(abs(x) for x in out[-1][3]) < 0.02  # and with −δ̂ in the loop the mass holds its point


@pytest.mark.parametrize("kind,limit", [("dhgo", 0.15), ("dhgo-sat", 0.55), ("eso", 0.65)])
def test_tracks_a_sinusoidal_force_and_holds_position_better_than_pd(kind, limit):
    out = point_mass(kind, 5.0, 1.0, gusts, seconds=10.0)
    assert worst_error(out, 3.0) < limit
    plain = point_mass(kind, 5.0, 1.0, gusts, seconds=10.0, compensate=False)
    held = max(abs(p[0]) for t, _, _, p in out if t > 3.0)
    pushed = max(abs(p[0]) for t, _, _, p in plain if t > 3.0)
    assert held < 0.3 * pushed


@pytest.mark.parametrize("h,c", [(OBS_HP_MAX, OBS_C_MAX), (OBS_HP_MAX, 0.05), (5.0, OBS_C_MAX)])
def test_dhgo_stays_stable_at_the_spec_limits(h, c):
    assert worst_error(point_mass("dhgo", h, c, gusts, seconds=6.0), 4.0) < 0.6  # δ peaks at 1.6 m/s²


@pytest.mark.parametrize("h,c", [(5.0, 6.0), (15.0, 3.0)])
def test_dhgo_diverges_beyond_the_c_limit(h, c):
    with pytest.raises(FloatingPointError):
        point_mass("dhgo", h, c, gusts, seconds=8.0)


def test_spec_refuses_gains_outside_the_range():
    g = default_gains()
    for name, value in (("obs_hp", OBS_HP_MAX + 1), ("obs_hp", OBS_HP_MIN / 2), ("obs_cp", OBS_C_MAX + 0.1),
                        ("obs_cp", 0.0), ("comp_pos", 0.5), ("comp_pos", 2)):
        with pytest.raises(ParamError, match=name):
            updated_gains(g, {name: value})


def test_applied_specific_force_is_gravity_minus_thrust_along_body_z():
    m = 1.45
    assert applied_specific_force(m * 9.81, m, 0.0, 0.0, 0.3) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # pitched nose-down by θ (FRD): the thrust vector leans forward, pushing north at heading 0, east at 90°
    a = applied_specific_force(m * 9.81, m, 0.0, -0.2, 0.0)
    assert a[0] == pytest.approx(9.81 * math.sin(0.2)) and abs(a[1]) < 1e-12
    a = applied_specific_force(m * 9.81, m, 0.0, -0.2, math.pi / 2)
    assert a[1] == pytest.approx(9.81 * math.sin(0.2)) and abs(a[0]) < 1e-9


# -- the full simulator ---------------------------------------------------------------------------

def vehicle(comp_pos=True, comp=True, rate_hz=500.0, pos_observer_input="applied", **fly):
    cfg = FlyConfig(rate_hz=rate_hz, **fly)
    gains = updated_gains(default_gains(), {"comp_en": float(comp), "comp_pos": float(comp_pos)})
    fc = FlightController(gains=gains, pos_observer_input=pos_observer_input)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    return SimVehicle(cfg.sim_config(), fc)


def fly(v, seconds, every_s=None, sample=None):
    """Tick for ``seconds``; returns the worst horizontal nav distance from the hover point (m)."""
    return fly_worst(v, seconds, every_s, sample)[0]


def fly_worst(v, seconds, every_s=None, sample=None):
    """(worst horizontal nav distance m, worst true tilt °) over ``seconds``."""
    worst, tilt, n = 0.0, 0.0, int(round(seconds / v.dt_s))
    every = None if every_s is None else max(1, int(round(every_s / v.dt_s)))
    for k in range(n):
        v.tick()
        m = v.measurement
        worst = max(worst, math.hypot(m.pos_n_m, m.pos_e_m))
        r, p, _ = v.sim.truth.euler_rad
        tilt = max(tilt, abs(r), abs(p))
        if every is not None and k % every == 0:
            sample(v)
    return worst, math.degrees(tilt)


def test_commanded_input_destabilises_position_compensation_and_the_applied_force_does_not():
    """Fed the position loop's command, the observer takes the attitude loop's lag (~0.3 s, not
    the motors' 20 ms) for a disturbance and −δ̂_p feeds it back: a violent limit cycle that ends
    in the divergence fallback (measured at h_p = 5: tilt RMS 17°). Fed the specific force the
    lagged thrust gives along the measured body axis, the same loop holds level (DESIGN)."""
    commanded = vehicle(pos_observer_input="commanded")
    fly(commanded, 12.0)  # the limit cycle grows over ~10 s (measured: worst tilt 7° → 29° by 14 s)
    _, tilt_commanded = fly_worst(commanded, 6.0)
    applied = vehicle()
    fly(applied, 12.0)
    _, tilt_applied = fly_worst(applied, 6.0)
    assert tilt_commanded > 20.0
    assert tilt_applied < 12.0 and applied.fc.position_compensation and not applied.alert_texts()


@pytest.mark.parametrize("observer", ["dhgo", "eso"])
def test_full_loop_is_stable_at_the_highest_h_p(observer):
    cfg = FlyConfig(rate_hz=500.0)
    gains = updated_gains(default_gains(), {"comp_pos": 1.0, "obs_hp": OBS_HP_MAX, "obs_cp": OBS_C_MAX})
    fc = FlightController(gains=gains, observer=observer)
    fc.setpoint = Setpoint(position_ned_m=(0.0, 0.0, -10.0))
    v = SimVehicle(cfg.sim_config(), fc)
    fly(v, 4.0)
    worst, tilt = fly_worst(v, 8.0)
    assert worst < 1.0 and tilt < 12.0 and not v.alert_texts()


def test_switching_position_compensation_in_flight_is_bumpless():
    v = vehicle(comp_pos=False)
    fly(v, 8.0)  # the position integrator has settled against the wind
    for enable in (True, False):
        before = v.fc.position.acc_cmd
        v.fc.set_gains(updated_gains(v.fc.gains, {"comp_pos": float(enable)}))
        v.tick()
        after = v.fc.position.acc_cmd
        jump = max(abs(a - b) for a, b in zip(before, after))
        assert v.fc.position_compensation is enable
        assert jump < 0.1, f"a_cmd jumped by {jump:.2f} m/s² switching position compensation {'on' if enable else 'off'}"
        assert fly(v, 4.0) < 1.5


@pytest.mark.parametrize("speed,from_deg", [(4.0, 0.0), (8.0, 45.0), (12.0, 135.0), (12.0, 250.0), (6.0, 300.0)])
def test_wind_estimate_in_constant_wind(speed, from_deg):
    v = vehicle(wind_speed_m_s=speed, gust_m_s=0.0, wind_from_deg=from_deg, turbulence="constant")
    fly(v, 15.0)
    readings = []
    fly(v, 3.0, every_s=0.5, sample=lambda v: readings.append(v.fc.wind_estimate()))
    for w in readings:
        assert w.valid
        assert abs(w.speed_m_s - speed) <= 0.1 * speed, f"{w.speed_m_s:.2f} m/s for {speed:g}"
        assert abs((w.from_deg - from_deg + 180.0) % 360.0 - 180.0) <= 10.0, f"from {w.from_deg:.1f}° for {from_deg:g}°"


def test_wind_estimate_is_not_valid_before_the_observer_has_converged():
    v = vehicle(wind_speed_m_s=8.0, gust_m_s=0.0, turbulence="constant")
    fly(v, 1.0)
    assert not v.fc.wind_estimate().valid


def test_nan_falls_back_to_the_position_pid_with_an_alert_and_recovers():
    v = vehicle()
    fly(v, 4.0)
    good = v.sim.measure
    v.sim.measure = lambda: good()._replace(vel_n_m_s=float("nan"))
    for _ in range(25):
        v.tick()
    v.sim.measure = good
    worst = fly(v, 4.0)
    assert not v.fc.position_compensation and v.fc.gains["comp_pos"] == 0.0
    assert any("non-finite" in a and "position compensation off" in a for a in v.alert_texts())
    assert all(math.isfinite(x) for x in v.fc.pos_estimate)
    assert worst < 3.0  # and kept holding position on the PID


def test_diverging_translational_observer_is_reset_and_position_compensation_dropped():
    v = vehicle()
    fly(v, 3.0)
    v.fc.pos_observer.axes[1].estimate = 1e6  # no wind pushes a quad at 10⁵ g
    v.tick()
    assert not v.fc.position_compensation
    assert v.fc.compensation  # the attitude observer is fine: its compensation stays on
    assert any("translational observer diverged" in a for a in v.alert_texts())
    assert max(abs(x) for x in v.fc.pos_estimate) < 1.0
    assert fly(v, 3.0) < 3.0


def test_with_position_compensation_off_the_position_loop_ignores_the_observer():
    """Off is today's position PID: a translational observer fed nonsense changes nothing."""
    calm = dict(wind_speed_m_s=6.1, gust_m_s=5.6)
    a, b = vehicle(comp_pos=False, **calm), vehicle(comp_pos=False, **calm)
    fly(a, 1.0)
    fly(b, 1.0)
    b.fc.pos_observer_input = "commanded"  # a different (wrong) input: another δ̂_p entirely
    for _ in range(1000):
        a.tick()
        b.tick()
    assert a.fc.pos_estimate != b.fc.pos_estimate
    assert a.fc.motor_cmd_n == b.fc.motor_cmd_n and tuple(a.sim.state) == tuple(b.sim.state)
