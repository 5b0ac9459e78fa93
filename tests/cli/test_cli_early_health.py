"""``serve``'s first seconds (app/cli/early_health.py): on the bound HTTP port, before the app is
imported, health says "starting", the page says so, anything else is 503 with the reason; after
``stop()`` the socket is handed over still listening (a connection made then waits for its next owner)."""
from __future__ import annotations

import json
import socket
import urllib.error
import urllib.request

import pytest

from app.cli.early_health import EarlyAnswers, bind_http_socket


@pytest.fixture()
def early():
    sock = bind_http_socket("127.0.0.1", 0)
    answers = EarlyAnswers(sock, source="sim", speedup=5.0).start()
    yield answers
    answers.stop()
    sock.close()


def _url(early, path: str) -> str:
    return f"http://127.0.0.1:{early.sock.getsockname()[1]}{path}"


def test_health_says_starting_with_the_reason(early):
    with urllib.request.urlopen(_url(early, "/api/health?x=1"), timeout=10) as r:
        body = json.loads(r.read())
        assert r.status == 200 and r.headers["Connection"] == "close"
    assert body["status"] == "starting" and "loading" in body["starting_reason"]
    assert body["speedup"] == 5.0 and body["loop_hz"] == 0.0


def test_the_page_says_starting_and_every_other_request_is_503_with_the_reason(early):
    with urllib.request.urlopen(_url(early, "/"), timeout=10) as r:
        assert "gustguard is starting" in r.read().decode()
    for method, path in (("PUT", "/api/compensation"), ("GET", "/api/state"), ("POST", "/api/reset")):
        req = urllib.request.Request(_url(early, path), method=method, data=b"{}" if method != "GET" else None)
        with pytest.raises(urllib.error.HTTPError) as err:
            urllib.request.urlopen(req, timeout=10)
        assert err.value.code == 503 and "starting" in json.loads(err.value.read())["detail"]
        assert err.value.headers["Retry-After"] == "2"


def test_a_garbage_request_does_not_stop_the_answers(early):
    with socket.create_connection(early.sock.getsockname(), timeout=10) as c:
        c.sendall(b"\x00\xff nonsense\r\n\r\n")
        assert c.recv(100).startswith(b"HTTP/1.1 503")
    with urllib.request.urlopen(_url(early, "/api/health"), timeout=10) as r:
        assert r.status == 200


def test_after_stop_the_socket_is_handed_over_still_listening(early):
    early.stop()
    with socket.create_connection(early.sock.getsockname(), timeout=10):
        conn, _ = early.sock.accept()  # the next owner (uvicorn) takes it from the backlog
        conn.close()
    assert early.answered == 0
