"""`gustguard sweep --ray`: the same sweep as Ray tasks on a local Ray instance the test starts
equals the local run, case by case (Ray is the optional extra; skipped where it is not installed)."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from app.sweep.cli import sweep_result  # noqa: E402
from app.sweep.grid import SweepOptions  # noqa: E402

pytestmark = [pytest.mark.slow]

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def local_ray():
    # the workers import this checkout, as the test process does
    path = os.pathsep.join(p for p in (str(REPO), os.environ.get("PYTHONPATH", "")) if p)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False,
             runtime_env={"env_vars": {"PYTHONPATH": path}})
    yield
    ray.shutdown()


def test_ray_sweep_equals_the_local_sweep(local_ray):
    options = SweepOptions(wind_speeds_m_s=(4.0,), gusts_m_s=(2.0,), turbulences=("dryden",), seeds=2, hs=(30.0,),
                           cs=(1.0,), compensations=("off", "on"), duration_s=6.0)
    on_ray = sweep_result(options, workers=None, ray="auto")  # Ray is up: its tasks run the chunks
    local = sweep_result(options, workers=1, ray=None)
    assert on_ray["config"]["ray"] == "auto" and local["config"]["ray"] is None
    assert on_ray["vehicle_steps"] == local["vehicle_steps"] == 4 * 6000
    assert on_ray["cases"] == local["cases"]  # every median, p90 and diverged count, to the last bit
    medians = {c["attitude_rms_deg"]["median"] for c in local["cases"]}
    assert len(medians) == 2  # PID and DHGO differ: the comparison is not between identical numbers
