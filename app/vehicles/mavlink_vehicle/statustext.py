"""STATUSTEXT as the vehicle sends it: ASCII, in chunks of 50 characters, each kind of text
(its ``key``) at most once every REPEAT_S unless forced."""
from __future__ import annotations

from app.vehicles.mavlink_common import mavlink

SEV_CRITICAL, SEV_ERROR, SEV_WARNING, SEV_NOTICE, SEV_INFO = 2, 3, 4, 5, 6  # MAV_SEVERITY
REPEAT_S = 5.0
CHUNK_CHARS = 50


def ascii_text(text: str) -> str:
    for a, b in (("δ̂", "d_hat"), ("δ", "d"), ("≥", ">="), ("≤", "<="), ("²", "^2"), ("°", " deg"), ("·", "*"),
                 ("→", "->"), ("–", "-"), ("—", "-"), ("±", "+/-")):
        text = text.replace(a, b)
    return text.encode("ascii", "replace").decode("ascii")


class StatusTexts:
    """When each key was last sent (monotonic s), and the id of the last chunked text."""

    def __init__(self) -> None:
        self._last_sent_s: dict[str, float] = {}
        self._chunked_id = 0

    def allow(self, key: str, now_s: float, force: bool = False) -> bool:
        """True, and noted as sent now, unless ``key`` went out less than REPEAT_S ago (``force``: always)."""
        if not force and now_s - self._last_sent_s.get(key, -1e9) < REPEAT_S:
            return False
        self._last_sent_s[key] = now_s
        return True

    def messages(self, text: str, severity: int) -> list:
        """The STATUSTEXT message(s) of ``text``: one, or chunks sharing an id (the MAVLink 2 extension)."""
        text = ascii_text(text)
        chunks = [text[i:i + CHUNK_CHARS] for i in range(0, len(text), CHUNK_CHARS)] or [""]
        msgs = []
        if len(chunks) == 1:
            msgs.append(mavlink.MAVLink_statustext_message(severity, chunks[0].encode(), 0, 0))
        else:
            self._chunked_id = self._chunked_id % 65535 + 1
            for i, chunk in enumerate(chunks):
                msgs.append(mavlink.MAVLink_statustext_message(severity, chunk.encode(), self._chunked_id, i))
            if len(chunks[-1]) == CHUNK_CHARS:  # the spec's terminator for an exact multiple of 50
                msgs.append(mavlink.MAVLink_statustext_message(severity, b"", self._chunked_id, len(chunks)))
        return msgs
