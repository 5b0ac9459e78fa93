"""What the link reads out of the vehicle's telemetry: message fields to plain values."""
from __future__ import annotations


def mavlink_text(raw) -> str:
    """A char[] field (param id, STATUSTEXT text, DEBUG_VECT name) up to its first NUL."""
    text = raw if isinstance(raw, str) else raw.decode("ascii", "replace")
    return text.split("\x00", 1)[0]
