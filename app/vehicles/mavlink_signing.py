"""MAVLink 2 message signing as the MAVLink guide describes it (https://mavlink.io/en/guide/message_signing.html):
a 32-byte secret key shared by the ground station and the vehicle, every message signed (link id,
48-bit timestamp, SHA-256 signature), done by pymavlink (``mavfile.setup_signing``).

- ``load_signing_key(path)``: the key from a file: 32 raw bytes, 64 hex digits, or any other text as a
  passphrase (its SHA-256, as QGroundControl derives a key from one); a missing or empty file is a ValueError.
- ``setup_signing_message``: SETUP_SIGNING, which gives a vehicle the key — in the clear, so only over a
  trusted link (a USB cable, before the radio flight), as MAVProxy's ``signing setup`` does.
- ``SigningPolicy``: which unsigned messages a signing end still accepts: the vehicle none but
  RADIO_STATUS (a SiK radio's own, never signed); the ground station also the vehicle's telemetry until the
  vehicle has signed once (a vehicle not given the key yet), none after.
"""
from __future__ import annotations

import hashlib
import time
from pathlib import Path

from app.vehicles.mavlink_common import mavlink

KEY_BYTES = 32
SIGNING_EPOCH_UNIX_S = 1420070400  # 2015-01-01 00:00 UTC: MAVLink's signing timestamps count 10 µs from it


def load_signing_key(path: str | Path) -> bytes:
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"MAVLink signing key {path}: {exc.strerror or exc}") from None
    if len(raw) == KEY_BYTES:
        return raw
    text = raw.decode("utf-8", "replace").strip()
    if not text:
        raise ValueError(f"MAVLink signing key {path}: the file is empty")
    if len(text) == 2 * KEY_BYTES:
        try:
            return bytes.fromhex(text)
        except ValueError:
            pass
    return hashlib.sha256(text.encode("utf-8")).digest()  # a passphrase, as QGroundControl takes one


def signing_timestamp(now_unix_s: float | None = None) -> int:
    t = time.time() if now_unix_s is None else now_unix_s
    return int((t - SIGNING_EPOCH_UNIX_S) * 1e5)


def setup_signing_message(target: tuple[int, int], key: bytes):
    """SETUP_SIGNING for the vehicle ``target`` (system, component): its key and a starting timestamp."""
    return mavlink.MAVLink_setup_signing_message(target[0], target[1], list(key), signing_timestamp())


class SigningPolicy:
    """The allow_unsigned_callback of one end (see the module doc)."""

    def __init__(self, ground: bool) -> None:
        self.ground = ground
        self.peer_signs = False  # the ground side: the vehicle has sent a signed message

    def __call__(self, mav, msg_id: int) -> bool:
        if msg_id == mavlink.MAVLINK_MSG_ID_RADIO_STATUS:
            return True
        if self.ground:
            if not self.peer_signs and getattr(mav.signing, "goodsig_count", 0) > 0:
                self.peer_signs = True
            return not self.peer_signs
        return False


def signing_status(mav, key_given: bool) -> dict:
    """What the page shows of the link's signing (the counters pymavlink keeps)."""
    s = getattr(mav, "signing", None)
    if not key_given or s is None or s.secret_key is None:
        return {"enabled": False}
    return {"enabled": True, "signed_in": s.goodsig_count, "bad_signature": s.badsig_count,
            "unsigned_in": s.unsigned_count, "rejected": s.reject_count}
