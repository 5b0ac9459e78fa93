"""The simulator's flat ground: a vehicle cannot sink through it, rests level on it, and lifts off."""
import math

from sim.ground import GroundContact
from sim.simulator import SimConfig, Simulator
from sim.wind import WindConfig


def still_air_sim(start_d_m: float) -> Simulator:
    return Simulator(SimConfig(wind=WindConfig(model="constant", speed_m_s=0.0, gust_m_s=0.0),
                               start_position_ned_m=(0.0, 0.0, start_d_m)))


def test_motors_off_it_falls_onto_the_ground_and_rests_level():
    sim = still_air_sim(-2.0)
    ground = GroundContact(sim.config.airframe.mass_kg)
    sim.state[6:10] = (math.cos(0.05), math.sin(0.05), 0.0, 0.0)  # a little roll (0.1 rad)
    rested = []
    for _ in range(3000):  # 3 s at 1 kHz
        sim.step((0.0, 0.0, 0.0, 0.0))
        rested.append(ground.apply(sim))
    assert not rested[0] and rested[-1]  # in the air at first, on the ground at the end
    assert sim.state[2] == 0.0  # not below d = 0
    assert all(sim.state[3:6] == 0.0) and all(sim.state[10:13] == 0.0)  # no sliding, no rates
    assert abs(sim.state[7]) < 1e-12 and abs(sim.state[8]) < 1e-12  # level (qx = qy = 0)


def test_thrust_above_weight_lifts_off():
    sim = still_air_sim(0.0)
    ground = GroundContact(sim.config.airframe.mass_kg)
    for _ in range(200):  # idle thrust: it stays put
        sim.step((0.5, 0.5, 0.5, 0.5))
        assert ground.apply(sim)
    full = sim.config.airframe.motor_thrust_max_n
    for _ in range(500):
        sim.step((full, full, full, full))
        ground.apply(sim)
    assert not ground.on_ground and sim.state[2] < -0.1  # climbing (NED: up is negative d)
