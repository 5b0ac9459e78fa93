"""The Docker image as a user runs it: built from the Dockerfile unchanged, run with a remapped
host port and a named log volume, then checked through that port only — the token URL in the
log, /api/health, the page, the 3D view (/viser/ and its WebSocket, relayed by the app), one
operator action, the HEALTHCHECK, a clean ``docker stop`` and the flight log kept on the volume.

Needs a Docker daemon and the Dockerfile's base image (no registry is reachable here: CI makes
it from Debian's packages with ``.ci/docker-base``). Skipped when no daemon answers, unless
``GUSTGUARD_REQUIRE_DOCKER=1`` (set by ``.ci/run``): then a missing daemon or base fails.
``docker build`` reuses the layers ``.ci/run`` built a moment before, so it takes seconds here.
"""
from __future__ import annotations

import json
import os
import re
import secrets
import shutil
import subprocess
import time

import httpx
import pytest

from tests.support.dashboard_proc import REPO, free_port

pytestmark = [pytest.mark.docker, pytest.mark.slow]

REQUIRE = os.environ.get("GUSTGUARD_REQUIRE_DOCKER") == "1"
IMAGE = os.environ.get("GUSTGUARD_DOCKER_IMAGE", "gustguard:test")
BUILD_TIMEOUT_S = 1800  # from scratch on a loaded 2-core box; cached layers take seconds
TOKEN_URL = re.compile(r"http://127\.0\.0\.1:8000/\?token=([A-Za-z0-9_-]+)")


def docker(*args: str, timeout: float = 120, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["docker", *args], capture_output=True, text=True, timeout=timeout, check=check)


def base_image() -> str:
    for line in (REPO / "Dockerfile").read_text().splitlines():
        if line.startswith("FROM "):
            return line.split()[1]
    raise AssertionError("the Dockerfile has no FROM")


def _unavailable(reason: str):
    if REQUIRE:
        pytest.fail(f"GUSTGUARD_REQUIRE_DOCKER=1 but {reason}")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def image() -> str:
    if shutil.which("docker") is None:
        _unavailable("no docker CLI")
    try:
        info = docker("info", "--format", "{{.ServerVersion}}", timeout=30, check=False)
    except subprocess.TimeoutExpired:
        info = None
    if info is None or info.returncode != 0:
        _unavailable("no Docker daemon answers (.ci/run starts one)")
    base = base_image()
    if docker("image", "inspect", base, check=False).returncode != 0:
        _unavailable(f"the base image {base} is not here (no registry: make it with .ci/docker-base)")
    build = docker("build", "-q", "-t", IMAGE, str(REPO), timeout=BUILD_TIMEOUT_S, check=False)
    assert build.returncode == 0, build.stderr[-3000:]
    return IMAGE


@pytest.fixture(scope="module")
def container(image):
    name = f"gustguard-test-{secrets.token_hex(4)}"
    volume = f"{name}-logs"
    port = free_port()  # not 8000: the page must work through any host port
    docker("volume", "create", volume)
    run = docker("run", "-d", "--name", name, "-p", f"127.0.0.1:{port}:8000",
                 "-v", f"{volume}:/home/gustguard/logs", image)
    box = {"name": name, "volume": volume, "port": port, "base": f"http://127.0.0.1:{port}", "id": run.stdout.strip()}
    try:
        deadline = time.monotonic() + 120
        while True:
            logs = docker("logs", name, check=False)
            text = logs.stdout + logs.stderr
            found = TOKEN_URL.search(text)
            state = json.loads(docker("inspect", name).stdout)[0]["State"]
            if found:
                break
            assert state["Running"], f"the container exited:\n{text}"
            assert time.monotonic() < deadline, f"no token URL in the log:\n{text}"
            time.sleep(0.5)
        box["token"] = found.group(1)
        box["log"] = text
        while True:  # the page answers through the remapped port, and the flight loop runs (not "starting")
            try:
                r = httpx.get(box["base"] + "/api/health", timeout=5)
                if r.status_code == 200 and r.json().get("status") == "ok":
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, f"/api/health did not answer:\n{docker('logs', name).stderr}"
            time.sleep(0.5)
        yield box
    finally:
        docker("rm", "-f", name, check=False)
        docker("volume", "rm", "-f", volume, check=False)


def test_the_log_offers_a_url_to_open(container):
    log = container["log"]
    # gustguard's first line (docker logs gives stdout and stderr apart, so viser's stdout banner
    # may come before it in the captured text)
    first = next((line for line in log.splitlines() if line.startswith("gustguard:")), "")
    assert "gustguard: dashboard on http://127.0.0.1:8000/" in first, log
    assert "http://0.0.0.0" not in log, log
    assert len(container["token"]) >= 16


def test_health_and_page_through_the_remapped_port(container):
    health = httpx.get(container["base"] + "/api/health", timeout=10).json()
    assert health["status"] == "ok" and health["source"] == "sim"
    page = httpx.get(container["base"] + "/", timeout=10)
    assert page.status_code == 200 and "gustguard" in page.text and "app.js" in page.text
    js = httpx.get(container["base"] + "/app.js", timeout=10).text
    assert "/viser/t/" in js  # the page embeds the 3D view from its own origin, not the container's 8080


def test_3d_view_through_the_remapped_port(container):
    page = httpx.get(container["base"] + "/viser/t/dockertest123/", timeout=30)
    assert page.status_code == 200 and "Viser" in page.text
    from websockets.sync.client import connect

    import viser

    url = f"ws://127.0.0.1:{container['port']}/viser/t/dockertest123"
    with connect(url, subprotocols=[f"viser-v{viser.__version__}"], max_size=None, open_timeout=30,
                 origin=container["base"]) as ws:
        assert ws.subprotocol == f"viser-v{viser.__version__}"
        first = ws.recv(timeout=30)  # the scene, relayed from the container's viser server
        assert isinstance(first, bytes) and len(first) > 0


def test_the_default_command_flies_a_survey(container):
    """The image's CMD runs ``serve --demo-survey``: a survey is being flown, photos are taken."""
    base = container["base"]
    deadline = time.monotonic() + 180
    photos = []
    while time.monotonic() < deadline:
        m = httpx.get(base + "/api/state", timeout=10).json()["mission"]
        if m["state"] == "flying":
            photos.append(m["photos_taken"])
            if photos[-1] > photos[0]:
                break
        time.sleep(1.0)
    assert photos and photos[-1] > photos[0], photos


def test_an_operator_action_and_a_refused_viewer(container):
    base, auth = container["base"], {"Authorization": f"Bearer {container['token']}"}
    assert httpx.put(base + "/api/compensation", json={"enabled": False}, timeout=10).status_code == 401
    assert httpx.get(base + "/api/state", timeout=10).json()["compensation"] is True
    r = httpx.put(base + "/api/compensation", json={"enabled": False}, headers=auth, timeout=10)
    assert r.status_code == 200, r.text
    assert httpx.get(base + "/api/state", timeout=10).json()["compensation"] is False
    assert httpx.put(base + "/api/compensation", json={"enabled": True}, headers=auth, timeout=10).status_code == 200


def test_healthcheck_turns_healthy(container):
    deadline = time.monotonic() + 120  # start period 30 s, every 15 s
    while True:
        health = json.loads(docker("inspect", container["name"]).stdout)[0]["State"].get("Health") or {}
        if health.get("Status") == "healthy":
            return
        assert health.get("Status") != "unhealthy", health
        assert time.monotonic() < deadline, health
        time.sleep(1.0)


def test_docker_stop_is_clean_and_the_logs_stay_on_the_volume(container):
    t0 = time.monotonic()
    docker("stop", "-t", "30", container["name"], timeout=60)
    stop_s = time.monotonic() - t0
    state = json.loads(docker("inspect", container["name"]).stdout)[0]["State"]
    log = docker("logs", container["name"]).stderr
    assert state["ExitCode"] != 137 and stop_s < 30, (state, stop_s, log[-2000:])  # not killed at the timeout
    assert state["ExitCode"] in (0, 143), (state, log[-2000:])  # 143: SIGTERM, re-raised after a clean shutdown
    assert "Traceback" not in log, log[-3000:]
    assert "gustguard stopped" in log or "Finished server process" in log, log[-2000:]
    print(f"docker stop: {stop_s:.1f} s, exit code {state['ExitCode']}")
    ls = docker("run", "--rm", "-v", f"{container['volume']}:/logs", "--entrypoint", "ls", IMAGE, "/logs")
    assert re.search(r"gustguard-\S+", ls.stdout), ls.stdout  # the session survives the container
