"""The viser server of the dashboard: scene + panel + charts, driven by one updater thread that
reads the source's latest snapshot at its own rates (never blocking the flight loop).

The scene and the charts are shared by every tab; the control panel is built per tab when it
connects (``client.gui``), so each tab is a viewer until the operator token unlocks it
(app/view/panel.py). The camera is per tab too: follow / map / free (app/view/camera.py), chosen
in the tab's "Camera" control or, for the page's embedded view, by POST /api/view/camera with the
page tab's id (the relay names it in the ``X-Gustguard-Tab`` handshake header). viser's control
panel starts minimised, so the scene has the space; its button brings the controls back."""
from __future__ import annotations

import logging
import threading
import time

import numpy as np
import viser

from app.live.holder import SourceHolder
from app.view.camera import MODES, CameraDirector, camera_reported
from app.view.charts import SAMPLE_HZ, LiveCharts
from app.view.frames import ned_to_viser
from app.view.panel import ControlPanel
from app.view.proxy import FORWARDED_HEADER, OPERATOR_HEADER, TAB_HEADER
from app.view.scene import TRAIL_HZ, VIEW_DEFAULT_M, QuadScene

log = logging.getLogger(__name__)

POSE_HZ = 40.0  # quad pose (the updater's wake rate; the others are divisors of it)
ARROWS_HZ = 10.0  # arrows, setpoint
CHART_PUSH_HZ = 10.0  # uPlot data to the browsers (sampled at SAMPLE_HZ)
PANEL_HZ = 5.0  # controls and labels copied from the source
CAMERA_HZ = 10.0  # follow-mode cameras moved with the aircraft
VIEW_LEGEND = ("**3D view** — the tag ▼ marks the aircraft. Arrows: <span style='color:#00beff'>wind</span>, "
               "<span style='color:#c850ff'>estimated wind</span>, <span style='color:#ff8c00'>push the "
               "observer feels</span>. <span style='color:#c828a0'>Trail</span>: the last minute; green ball: "
               "where it is asked to be; <span style='color:#192d82'>survey plan</span>; grid 5 m, sections 25 m.")
HOVER_EXTENT_M = 15.0  # the map view without a survey: this far around the aircraft and its hold point


class ViserPortBusy(RuntimeError):
    pass


class DashboardView:
    def __init__(self, source: SourceHolder, host: str = "127.0.0.1", port: int = 8080, policy=None,
                 survey=None) -> None:
        self.source = source
        self.survey = survey  # app.survey.dashboard.SurveyService, drawn by a SurveyLayer when given
        self.survey_layer = None
        self.mission_layer = None
        self.policy = policy  # app.auth.AccessPolicy; None or a disabled one: every tab may act
        self.panels: dict[int, ControlPanel] = {}  # client id → that tab's panel
        self.cameras = CameraDirector()
        self._tabs: dict[int, str] = {}  # client id → the page tab it is embedded in (the relay says)
        self._camera_controls: dict[int, object] = {}  # client id → its "Camera" dropdown
        self._panels_lock = threading.Lock()
        self._gone: set[int] = set()
        self.host = host
        self.requested_port = port
        self.server: viser.ViserServer | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.updates = 0  # updater iterations, for tests/benchmarks

    @property
    def port(self) -> int:
        if self.server is None:
            raise RuntimeError("the 3D view is not running")
        return self.server.get_port()

    def start(self) -> None:
        server = viser.ViserServer(host=self.host, port=self.requested_port, label="gustguard", verbose=False)
        if self.requested_port != 0 and server.get_port() != self.requested_port:
            got = server.get_port()
            server.stop()  # viser silently moves to the next free port; an operator's bookmark would not
            raise ViserPortBusy(f"viser port {self.requested_port} is busy (viser offered {got}); "
                                f"choose another with --viser-port")
        self.server = server
        server.gui.configure_theme(dark_mode=True, show_share_button=False, brand_color=(255, 160, 0),
                                   control_width="medium")
        server.gui.main_panel.minimize()  # the scene gets the space; the panel's button opens it
        server.initial_camera.position = (-5.5, -5.5, 14.5)  # ENU: south-west of the hold point, above
        server.initial_camera.look_at = (0.0, 0.0, 10.0)  # the hold point (follow mode takes over)
        self.scene = QuadScene(server)
        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        with server.gui.add_folder("Legend", order=0.5, expand_by_default=False):
            server.gui.add_markdown(VIEW_LEGEND)
        with server.gui.add_folder("Charts (last 10 s)", order=1):
            self.charts = LiveCharts(server.gui)
        if self.survey is not None:
            from app.survey.survey_layer import SurveyLayer
            self.survey_layer = SurveyLayer(server)
        from app.view.mission_layer import MissionLayer
        self.mission_layer = MissionLayer(server, self.survey_layer)  # the live survey
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="gustguard-view", daemon=True)
        self._thread.start()

    # -- per-tab panels -------------------------------------------------------------
    def _client_who(self, client) -> str:
        try:  # viser keeps the websocket per client id; its peer address names the operator
            conn = self.server._websock_server._live_connections[client.client_id]
            forwarded = conn.request.headers.get(FORWARDED_HEADER)
            if forwarded and conn.remote_address[0] in ("127.0.0.1", "::1"):  # through the page's relay
                return f"operator@viser:{forwarded}"
            return f"operator@viser:{conn.remote_address[0]}"
        except Exception:
            return f"operator@viser-client-{client.client_id}"

    def _handshake_header(self, client, name: str) -> str | None:
        try:  # the headers of this client's WebSocket handshake (websockets' ServerConnection.request)
            conn = self.server._websock_server._live_connections[client.client_id]
            return conn.request.headers.get(name)
        except Exception:
            return None

    def _on_connect(self, client) -> None:
        policy = self.policy
        check = policy.allows if policy is not None and policy.enabled else None
        # the page's relay (app/view/proxy.py) vouches for a tab logged in on the page by sending
        # the token; a direct connection would have to know the token just the same
        page_login = check is not None and check(self._handshake_header(client, OPERATOR_HEADER) or "")
        tab = self._handshake_header(client, TAB_HEADER)
        self.cameras.set_mode(client.client_id, self.cameras.mode(client.client_id))  # placed afresh at first
        camera = client.gui.add_dropdown("Camera", MODES, initial_value=self.cameras.mode(client.client_id),
                                         hint="follow: chase the aircraft · map: the whole survey from above · "
                                              "free: stays where you put it", order=-2)

        def on_camera(event) -> None:
            if event.client is not None:  # (our own writes come with no client)
                self.cameras.set_mode(client.client_id, str(camera.value))
        camera.on_update(on_camera)
        panel = ControlPanel(client.gui, self.source, check_token=check, who=self._client_who(client),
                             logged_in=page_login)
        with self._panels_lock:
            if client.client_id in self._gone:  # it left while its panel was being built
                self._gone.discard(client.client_id)
                return
            self.panels[client.client_id] = panel
            self._camera_controls[client.client_id] = camera
            if tab:
                self._tabs[client.client_id] = tab

    def _on_disconnect(self, client) -> None:
        with self._panels_lock:
            if self.panels.pop(client.client_id, None) is None:
                self._gone.add(client.client_id)
            self._tabs.pop(client.client_id, None)
            self._camera_controls.pop(client.client_id, None)
        self.cameras.forget(client.client_id)

    # -- cameras ---------------------------------------------------------------------
    def _tab_clients(self, tab: str) -> list[int]:
        with self._panels_lock:
            return [cid for cid, t in self._tabs.items() if t == tab]

    def set_camera_mode(self, tab: str, mode: str) -> list[int]:
        """Put the 3D views embedded in page tab ``tab`` in camera ``mode`` (ValueError for an
        unknown mode); the client ids changed (none: that tab's view is not connected)."""
        if mode not in MODES:
            raise ValueError(f"camera mode must be one of {', '.join(MODES)}, got {mode!r}")
        ids = self._tab_clients(tab)
        for cid in ids:
            self.cameras.set_mode(cid, mode)
            control = self._camera_controls.get(cid)
            if control is not None and control.value != mode:
                control.value = mode  # its callback sees client None: not re-applied
        return ids

    def camera_states(self, tab: str) -> list[dict]:
        """The camera of each 3D view embedded in page tab ``tab``, as its browser last reported it
        (ENU, viser's convention: ``wxyz`` rotates camera → world, the camera looks along its +z
        with +y down; ``fov_rad`` vertical), with its mode."""
        server = self.server
        clients = server.get_clients() if server is not None else {}
        out = []
        for cid in self._tab_clients(tab):
            client = clients.get(cid)
            if client is None or not camera_reported(client.camera):
                continue
            cam = client.camera
            out.append({"client_id": cid, "mode": self.cameras.mode(cid),
                        "position": [float(x) for x in cam.position], "wxyz": [float(x) for x in cam.wxyz],
                        "look_at": [float(x) for x in cam.look_at], "fov_rad": float(cam.fov),
                        "image_width": int(cam.image_width), "image_height": int(cam.image_height),
                        "reported_unix_s": float(cam.update_timestamp)})
        return out

    def _update_cameras(self, snap) -> None:
        server = self.server
        clients = server.get_clients()
        p = ned_to_viser(snap.true_position_ned_m if snap.true_position_ned_m is not None else snap.position_ned_m)
        v = ned_to_viser(snap.velocity_ned_m_s)
        extent = self.mission_layer.extent_enu() if self.mission_layer is not None else None
        if extent is None:
            sp = ned_to_viser(snap.setpoint_ned_m)
            pts = np.array([p, sp])
            extent = (pts.min(axis=0) - HOVER_EXTENT_M, pts.max(axis=0) + HOVER_EXTENT_M)
            extent[0][2] = 0.0
        self.cameras.update(clients, p, v, extent)
        distances = [float(np.linalg.norm(np.asarray(c.camera.position) - p))
                     for c in clients.values() if camera_reported(c.camera)]
        self.scene.set_view_distance(min(distances) if distances else VIEW_DEFAULT_M)

    @property
    def panel(self) -> ControlPanel | None:
        """The first tab's panel (tests, benchmarks)."""
        with self._panels_lock:
            return next(iter(self.panels.values()), None)

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def _run(self) -> None:
        period = 1.0 / POSE_HZ
        sample_every = max(1, round(POSE_HZ / SAMPLE_HZ))
        arrows_every = max(1, round(POSE_HZ / ARROWS_HZ))
        trail_every = max(1, round(POSE_HZ / TRAIL_HZ))
        push_every = max(1, round(POSE_HZ / CHART_PUSH_HZ))
        panel_every = max(1, round(POSE_HZ / PANEL_HZ))
        camera_every = max(1, round(POSE_HZ / CAMERA_HZ))
        last_t = None
        k = 0
        next_wake = time.monotonic()
        while not self._stop.is_set():
            try:
                snap = self.source.snapshot()
                if last_t is not None and snap.t_s < last_t - 1e-6:
                    self.scene.clear_trail()
                last_t = snap.t_s
                self.scene.update_pose(snap)
                if k % sample_every == 0:
                    self.charts.sample(snap)
                if k % arrows_every == 0:
                    self.scene.update_arrows(snap)
                if k % trail_every == 3 % trail_every:
                    self.scene.update_trail(snap)
                if k % push_every == 1 % push_every:
                    self.charts.push(snap.t_s)
                if k % camera_every == 0:
                    self._update_cameras(snap)
                if k % panel_every == 2 % panel_every:
                    with self._panels_lock:
                        panels = list(self.panels.values())
                    for panel in panels:
                        panel.sync(snap)
                    if self.survey_layer is not None:
                        self.survey_layer.sync(self.survey)
                    if self.mission_layer is not None:
                        self.mission_layer.sync(self.source)
                        self.scene.ground.position = (0.0, 0.0, self.mission_layer.ground_z_m())
                    self.scene.update_labels(snap)
                self.updates += 1
            except Exception:  # the view must never die silently, nor take the server down
                log.exception("3D view update failed")
            k += 1
            next_wake += period
            delay = next_wake - time.monotonic()
            if delay < -period:  # fell behind (CPU starved): do not race to catch up
                next_wake = time.monotonic()
                delay = 0.0
            self._stop.wait(max(delay, 0.0))
