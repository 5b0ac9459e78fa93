"""MAVLink 2 signing between the dashboard's ``MavlinkSource`` and ``gustguard vehicle
--mavlink-signing-key`` (a subprocess, real UDP on loopback): the dashboard, holding the key, arms the
vehicle and changes a parameter; a second ground station on the same channel without the key (unsigned
messages) or with another key can do neither; the link reports itself signed both ways. A key file is
checked (missing, empty) and a passphrase gives the same key on both ends."""
from __future__ import annotations

import socket
import time

import pytest

from app.control.params import SPEC_BY_NAME
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_signing import load_signing_key
from app.vehicles.mavlink_link.source import MavlinkSource
from tests.support.mavlink_support import VehicleProcess, free_udp_port, poll


def _stranger_send(addr, msgs, key: bytes | None = None) -> None:
    """Messages from another ground station (system 250) straight to the vehicle's socket."""
    enc = mavlink.MAVLink(None, srcSystem=250, srcComponent=190)
    if key is not None:
        enc.signing.secret_key = key
        enc.signing.sign_outgoing = True
        enc.signing.timestamp = int((time.time() - 1420070400) * 1e5)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        for m in msgs:
            s.sendto(m.pack(enc), addr)


def test_a_key_file_is_read_or_refused_clearly(tmp_path):
    (tmp_path / "pass.txt").write_text("correct horse battery staple\n")
    assert len(load_signing_key(tmp_path / "pass.txt")) == 32
    (tmp_path / "hex.txt").write_text("ab" * 32)
    assert load_signing_key(tmp_path / "hex.txt") == bytes([0xAB]) * 32
    (tmp_path / "empty.txt").write_text("  \n")
    with pytest.raises(ValueError, match="empty"):
        load_signing_key(tmp_path / "empty.txt")
    with pytest.raises(ValueError, match="nope"):
        load_signing_key(tmp_path / "nope")


@pytest.mark.slow
def test_with_signing_only_the_key_holder_can_arm_or_set_a_parameter(tmp_path):
    key_file = tmp_path / "gustguard.key"
    key_file.write_text("a field-day passphrase\n")
    key = load_signing_key(key_file)
    port = free_udp_port()
    src = MavlinkSource(f"udpin:127.0.0.1:{port}", signing_key=key)
    src.start()
    vehicle = VehicleProcess(port, "--mavlink-signing-key", str(key_file), "--seed", "41").start()
    try:
        assert src.wait_connected(30.0), vehicle.log()
        assert poll(lambda: src.gustguard_onboard is True and len(src.params.reported) > 0, 20.0)
        assert poll(lambda: src.snapshot().link["signing"].get("signed_in", 0) > 20, 10.0), src.snapshot().link
        addr = next(iter(src.io.conn.clients))  # the vehicle's socket (the only one talking to us)
        comp = SPEC_BY_NAME["comp_en"].mavlink_id
        before = src.params.confirmed_gains(fill_defaults=True)["comp_en"]
        wanted = 0.0 if before else 1.0
        arm = mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0, 1, 0, 0, 0, 0, 0, 0)
        pset = mavlink.MAVLink_param_set_message(1, 1, comp.encode(), wanted, mavlink.MAV_PARAM_TYPE_REAL32)
        for k in (None, bytes(32)):  # unsigned, then signed with another key
            for _ in range(3):
                _stranger_send(addr, [arm, pset], k)
                time.sleep(0.3)
        time.sleep(2.0)
        assert not src.snapshot().armed, "a ground station without the key armed the vehicle"
        assert src.params.confirmed_gains(fill_defaults=True)["comp_en"] == before
        gains = src.set_gains({"comp_en": wanted})  # the dashboard, signed: confirmed by the vehicle
        assert gains["comp_en"] == wanted
        r = src.arm()
        assert r.confirmed and src.snapshot().armed
        sig = src.snapshot().link["signing"]
        assert sig["enabled"] and sig["signed_in"] > 0 and sig["bad_signature"] == 0, sig
    finally:
        src.stop()
        vehicle.kill()
