"""Session set-up shared by every test file.

Numba compiles the firmware's tick and the headless loops on first use and caches the machine code
(``cache=True``). From a clean checkout that first compile costs tens of CPU-seconds; it is paid here,
once, in the pytest process, so a test that starts a server or a vehicle subprocess (with its own
start-up timeout) loads the cache instead of compiling under that timeout.
"""
from __future__ import annotations

import pytest


@pytest.fixture(scope="session", autouse=True)
def _numba_cache_warm() -> None:
    from sim.simulator import SimConfig

    from app.control.firmware import FlightController
    from app.headless.fly import FlyConfig, fly_hover, fly_hover_batch
    from app.vehicles.sim_vehicle import SimVehicle

    vehicle = SimVehicle(SimConfig(), FlightController())
    for _ in range(3):
        vehicle.tick()
    vehicle.fc.wind_estimate()
    fly_hover(FlyConfig(duration_s=5.01), True, with_margins=False)  # the compiled hover loop
    # four sweep flights of one seed and wind: the loop that flies them in lanes (app/headless/lanes_loop.py)
    fly_hover_batch([(FlyConfig(duration_s=5.01), comp, False) for comp in (True, False, True, False)], workers=1,
                    with_margins=False, summary_only=True)


@pytest.fixture(scope="module")
def server():
    """A real ``gustguard serve`` (built-in simulator, free ports) for the test module that asks for it;
    a module with other needs defines its own ``server``."""
    from tests.support.dashboard_proc import ServerProcess

    srv = ServerProcess().start()
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def http(server):
    """The operator's HTTP client on ``server`` (its token; generous timeout for a loaded machine)."""
    import httpx

    with httpx.Client(base_url=server.base, timeout=60.0, headers=server.auth) as client:
        yield client
