"""A raw viser websocket client (no browser) for tests and the load benchmark.

It speaks viser's wire format (notes/viser.md; viser/infra/_infra.py): the server sends
windows of messages as ``[u64 msgpack size][u64 zstd size][zstd msgpack][binary buffers]``;
the client sends plain msgpack dicts. It announces a camera (a client counts as connected only
after its first camera message), keeps a table of the GUI components it was sent (uuid →
type, label, value, props), and can send GUI updates and button clicks — including for
controls the server shows as disabled, which is exactly what a hostile client would do.
"""
from __future__ import annotations

import threading
import time
from typing import Any, Optional

import msgspec
import numpy as np
import viser
import zstandard
from websockets.sync.client import connect

SUBPROTOCOL = f"viser-v{viser.__version__}"


class RawViserClient:
    def __init__(self, url: str, read: bool = True) -> None:
        """``url``: ws://host:port. ``read=False``: never read (a stalled client)."""
        self.ws = connect(url, subprotocols=[SUBPROTOCOL], max_size=None, compression=None, open_timeout=15)
        self.gui: dict[str, dict[str, Any]] = {}
        self.notifications: list[dict] = []
        self.positions: dict[str, tuple[float, float, float]] = {}  # scene node → latest SetPosition
        self.position_updates = 0
        self.scene: dict[str, str] = {}  # scene node name → the message type that made it
        self.scene_visible: dict[str, bool] = {}  # scene node name → latest visibility set
        self.bytes = 0
        self.windows = 0
        self.messages = 0
        self.error: Optional[BaseException] = None
        self._lock = threading.Lock()
        self._dctx = zstandard.ZstdDecompressor()
        self._closed = threading.Event()
        self.send({"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (3.0, 3.0, 3.0),
                   "fov": 1.0, "near": 0.01, "far": 1000.0, "image_height": 480, "image_width": 640,
                   "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)})
        self._thread = None
        if read:
            self._thread = threading.Thread(target=self._reader, daemon=True, name="raw-viser-client")
            self._thread.start()

    # -- sending --------------------------------------------------------------------------
    def send(self, message: dict) -> None:
        self.ws.send(msgspec.msgpack.encode(message))

    def set_value(self, uuid: str, value: Any) -> None:
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}})

    def click(self, uuid: str) -> None:
        self.set_value(uuid, True)

    # -- receiving ----------------------------------------------------------------------
    def _reader(self) -> None:
        try:
            while not self._closed.is_set():
                raw = self.ws.recv(timeout=None)
                self.bytes += len(raw)
                self.windows += 1
                if isinstance(raw, bytes) and len(raw) >= 16:
                    size = int.from_bytes(raw[8:16], "little")
                    inner = self._dctx.decompress(raw[16:16 + size])
                    payload = msgspec.msgpack.decode(inner)
                    buffers, offset = [], 16 + size
                    for n in payload.get("binaryBufferLengths", ()):
                        offset += (8 - offset % 8) % 8
                        buffers.append(raw[offset:offset + n])
                        offset += n
                    for m in payload.get("messages", ()):
                        self.messages += 1
                        self._handle(m, buffers)
        except BaseException as exc:  # closed by the server or by us
            self.error = exc

    def _handle(self, m: dict, buffers: list[bytes]) -> None:
        kind = m.get("type", "")
        if kind == "SetPositionMessage":
            pos = m.get("position")
            if isinstance(pos, dict) and "__binary_index" in pos:
                pos = np.frombuffer(buffers[pos["__binary_index"]], dtype=pos["dtype"])
            self.positions[m["name"]] = tuple(float(x) for x in pos)
            self.position_updates += 1
            return
        with self._lock:
            name = m.get("name")
            if isinstance(name, str) and not kind.startswith("Gui"):  # the scene's nodes, by name
                if kind == "RemoveSceneNodeMessage":
                    self.scene.pop(name, None)
                    self.scene_visible.pop(name, None)
                elif kind == "SetSceneNodeVisibilityMessage":
                    self.scene_visible[name] = bool(m.get("visible"))
                elif kind.endswith("Message") and not kind.startswith("Set"):
                    self.scene[name] = kind
                return
            if kind.startswith("Gui") and kind.endswith("Message") and "uuid" in m and "props" in m:
                self.gui[m["uuid"]] = {"type": kind, "label": m["props"].get("label"), "value": m.get("value"),
                                       "props": dict(m["props"])}
            elif kind == "GuiUpdateMessage" and m.get("uuid") in self.gui:
                entry = self.gui[m["uuid"]]
                for key, value in m.get("updates", {}).items():
                    if key == "value":
                        entry["value"] = value
                    else:
                        entry["props"][key] = value
            elif kind == "GuiRemoveMessage":
                self.gui.pop(m.get("uuid"), None)
            elif "Notification" in kind:
                self.notifications.append(m)

    def find(self, label: str, kind: Optional[str] = None, timeout_s: float = 15.0) -> str:
        """The uuid of the GUI component with this label (waits for it to arrive)."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                for uuid, entry in self.gui.items():
                    if entry["label"] == label and (kind is None or entry["type"] == kind):
                        return uuid
            time.sleep(0.05)
        with self._lock:
            labels = sorted(str(e["label"]) for e in self.gui.values())
        raise AssertionError(f"no GUI component {label!r} among {labels}")

    def entry(self, uuid: str) -> dict:
        with self._lock:
            e = self.gui[uuid]
            return {"type": e["type"], "label": e["label"], "value": e["value"], "props": dict(e["props"])}

    def close(self) -> None:
        self._closed.set()
        try:
            self.ws.close()
        except Exception:
            pass
