"""Observers on the paper's axis model η̈ = u + δ, in closed loop with a PD controller."""
import math
import random

import pytest

from app.control.observer_registry import make_observer


def run_axis(kind, h, c, disturbance, seconds=6.0, dt=1e-3, noise_rad=0.0, eps=0.002):
    """Fly one axis; returns (times, δ, δ̂) or raises FloatingPointError on divergence."""
    rnd = random.Random(1)
    obs = make_observer(kind, h, c, eps)
    eta = deta = 0.0
    obs.reset(eta, deta)
    out = []
    for k in range(int(seconds / dt)):
        t = k * dt
        d = disturbance(t)
        u = -20.0 * (6.0 * eta + deta)  # PD, no compensation: the observer only watches
        est = obs.update(eta + noise_rad * rnd.gauss(0, 1), deta + 2 * noise_rad * rnd.gauss(0, 1), u, dt)
        if not math.isfinite(est) or abs(est) > 1e4:
            raise FloatingPointError(f"diverged at t = {t:.2f} s")
        deta += dt * (u + d)
        eta += dt * deta
        out.append((t, d, est))
    return out


def paper_sines(t):
    """Eq. 32-like: a static part plus a sum of sines with fixed 'random' ν_i, φ_i."""
    return 4.0 + 2.0 * math.sin(0.9 * t + 0.3) + 1.5 * math.sin(2.3 * t + 1.1) + 0.8 * math.sin(5.1 * t + 2.0)


@pytest.mark.parametrize("kind", ["dhgo", "dhgo-sat", "eso"])
def test_converges_on_a_constant_disturbance(kind):
    out = run_axis(kind, 30.0, 1.0, lambda t: 5.0, seconds=3.0)
    late = [abs(e - d) for t, d, e in out if t > 1.5]
    assert max(late) < 0.05  # 1 % of the disturbance


@pytest.mark.parametrize("kind,noise_rad,limit", [("dhgo", 0.0, 0.06), ("dhgo-sat", 0.0, 0.3), ("eso", 0.0, 0.3),
                                                   ("dhgo", 0.0005, 0.15), ("eso", 0.0005, 0.3)])
def test_tracks_the_paper_sinusoid_sum(kind, noise_rad, limit):
    out = run_axis(kind, 30.0, 1.0, paper_sines, seconds=8.0, noise_rad=noise_rad)
    late = [(d, e) for t, d, e in out if t > 1.0]
    err = math.sqrt(sum((e - d) ** 2 for d, e in late) / len(late))
    mean = sum(d for d, _ in late) / len(late)
    spread = math.sqrt(sum((d - mean) ** 2 for d, _ in late) / len(late))
    assert err / spread < limit


@pytest.mark.parametrize("c", [0.5, 1.0, 1.5])
def test_dhgo_converges_inside_the_documented_c_limit(c):
    out = run_axis("dhgo", 30.0, c, paper_sines, seconds=5.0)
    late = [abs(e - d) for t, d, e in out if t > 4.0]
    assert max(late) < 0.5


@pytest.mark.parametrize("c", [3.0, 4.0])
def test_dhgo_diverges_well_outside_the_c_limit(c):
    with pytest.raises(FloatingPointError):
        run_axis("dhgo", 30.0, c, paper_sines, seconds=6.0)


def test_boundary_layer_chatters_less_than_sign():
    def chatter(kind):
        out = run_axis(kind, 30.0, 1.0, lambda t: 5.0, seconds=3.0, noise_rad=0.001)
        est = [e for t, _, e in out if t > 1.5]
        return sum(abs(b - a) for a, b in zip(est, est[1:]))
    assert chatter("dhgo-sat") < chatter("dhgo")


def test_unknown_observer_is_refused():
    with pytest.raises(ValueError, match="unknown observer"):
        make_observer("kalman", 30.0, 1.0, 0.002)
