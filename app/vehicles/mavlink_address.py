"""MAVLink connection strings, checked before anything is opened (no pymavlink needed).

``check_connection_string`` is the syntax every MAVLink end takes (``udpin:``, ``udpout:``,
``udp:``, ``udpbcast:``, ``tcp:``, ``tcpin:`` HOST:PORT, or a serial device): a port 1–65535 and
a host that is a dotted IPv4 address with every part 0–255 (``999.1.1.1`` is refused) or a DNS
name. ``check_cli_connection`` is what the command lines take: the same, and for a serial device
(anything without one of those prefixes, e.g. ``/dev/ttyACM0,57600``) the device must exist —
``bogus`` is a typo, not a device to retry forever.
"""
from __future__ import annotations

import ipaddress
import os
import re

NETWORK_PREFIXES = ("udpin:", "udpout:", "udp:", "udpbcast:", "tcp:", "tcpin:")
_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")
EXAMPLE = "udpin:0.0.0.0:14550, udpout:127.0.0.1:14550, tcp:HOST:5760 or a serial device such as /dev/ttyACM0,57600"


def _host_problem(host: str) -> str | None:
    if not host:
        return "no host"
    if re.fullmatch(r"[0-9.]+", host):
        try:
            ipaddress.IPv4Address(host)
        except ValueError:
            return f"{host} is not an IPv4 address (four numbers 0-255)"
        return None
    if len(host) > 253 or not all(_LABEL.match(label) for label in host.rstrip(".").split(".")):
        return f"{host!r} is not a host name or IPv4 address"
    return None


def check_connection_string(connection: object) -> str:
    """The connection string (stripped), or ValueError saying what is wrong with it."""
    if not isinstance(connection, str) or not connection.strip():
        raise ValueError(f"MAVLink connection must be a non-empty string such as {EXAMPLE}")
    c = connection.strip()
    for prefix in NETWORK_PREFIXES:
        if c.startswith(prefix):
            host, sep, port = c[len(prefix):].rpartition(":")
            if not sep or not port.isdigit() or not 0 < int(port) < 65536:
                raise ValueError(f"MAVLink connection {c!r}: expected {prefix}HOST:PORT with a port 1-65535")
            problem = _host_problem(host)
            if problem is not None:
                raise ValueError(f"MAVLink connection {c!r}: {problem}")
            return c
    return c  # a serial device (/dev/ttyACM0, COM3, /dev/ttyUSB0,57600) or another pymavlink form


def check_cli_connection(connection: str) -> str:
    """``check_connection_string``, and a serial device must exist (with an optional ,BAUD)."""
    c = check_connection_string(connection)
    if c.startswith(NETWORK_PREFIXES):
        return c
    device, sep, baud = c.partition(",")
    if sep and not (baud.isdigit() and int(baud) > 0):
        raise ValueError(f"MAVLink connection {c!r}: the baud rate after ',' must be a positive whole number")
    if re.fullmatch(r"COM\d+", device, flags=re.IGNORECASE) and os.name == "nt":
        return c
    if not os.path.exists(device):
        raise ValueError(f"MAVLink connection {c!r}: no serial device {device} (expected {EXAMPLE})")
    return c
