"""The viser tuning panel: compensation switch, gain sliders built from PARAM_SPECS, simulator
wind controls, pause and reset. Every change goes through the SourceHolder (its journal); changes made
elsewhere (the HTTP API) are copied back into the controls by ``sync``.

Access control: one panel per browser tab (``client.gui``, built when the tab connects). With a
token policy the tab starts as a *viewer*: its controls are shown disabled, and every change
it sends is refused **on the server** (viser does not enforce ``disabled``: a hand-made
websocket client can send updates for a disabled control) until the operator token is typed
into that tab's "operator token" field. Unlocking one tab unlocks nobody else.

Echo guard: assigning ``handle.value`` from Python runs the ``on_update`` callbacks in the
assigning thread with ``event.client is None`` (notes/viser.md §4); those are ignored, so only a
browser's change reaches the source. ``sync`` only writes a control when the source's value
changed since it last looked, so it never fights an operator's drag in flight.
"""
from __future__ import annotations

import logging
import math
import threading
import time
from typing import Callable, Optional

import viser

from app import wind_spec
from app.control.observer_registry import OBSERVER_LABELS
from app.control.params import PARAM_SPECS, ParamSpec
from app.live.capabilities import SIMULATED
from app.live.holder import SourceHolder, acting_as
from app.live.snapshot import Snapshot
from app.live.source import NotSupported, SourceUnavailable, WindSettings
from app.view.units import kmh

log = logging.getLogger(__name__)
REFUSALS = (ValueError, NotSupported, SourceUnavailable, TimeoutError)  # ParamError is a ValueError
UNLOCK_RETRY_S = 1.0  # a tab may try one token per second
SWITCH_LABELS = {"comp_en": "Compensation (DHGO)", "comp_pos": "Position compensation"}


def observer_flown(source: SourceHolder) -> Optional[str]:
    """The observer the live built-in simulator flies (its config's: a DHGO kind, the ESO or INDI);
    None for a source that does not say (a vehicle's ground-side DHGO)."""
    sim = source.live_capabilities.get(SIMULATED)
    return None if sim is None else sim.config.observer


def switch_label(name: str, observer: Optional[str] = None) -> str:
    """A switch's label; the compensation switch names the ``observer`` it flies when known."""
    if name == "comp_en" and observer in OBSERVER_LABELS:
        return f"Compensation ({OBSERVER_LABELS[observer]})"
    return SWITCH_LABELS.get(name, name)


def is_switch(spec: ParamSpec) -> bool:
    return spec.integer and spec.min == 0 and spec.max == 1


def slider_label(spec: ParamSpec) -> str:
    return f"{spec.name} [{spec.unit}]" if spec.unit else spec.name


class ControlPanel:
    def __init__(self, gui, source: SourceHolder, *, check_token: Optional[Callable[[str], bool]] = None,
                 who: str = "operator@viser", logged_in: bool = False) -> None:
        """``gui``: a tab's ``client.gui`` (or ``server.gui`` for a shared panel). ``check_token``:
        the access policy's token check; None = no access control (every tab may act).
        ``logged_in``: the tab is the page's embedded panel of a logged-in operator (its relay
        presented the token, app/view/proxy.py): it starts unlocked, without asking again."""
        self.source = source
        self.who = who
        self._check_token = check_token
        self.logged_in = bool(logged_in and check_token is not None)
        self.unlocked = check_token is None or self.logged_in
        self._last_try = 0.0
        self._last_refusal_noted = -1e9
        self._lock = threading.Lock()
        snap = source.snapshot()
        self._seen: dict[str, object] = {}
        self.controls: dict[str, object] = {}  # gain name → checkbox or slider
        self.inputs: list = []  # every control that acts, disabled while locked

        if check_token is not None:
            with gui.add_folder("Operator", order=-1):
                self.role_text = gui.add_markdown(self._role_text())
                self.token_field = gui.add_text("operator token", initial_value="",
                                                hint="the token printed by `gustguard serve` (the ?token= of the login URL)")
                self.unlock_button = gui.add_button("Unlock controls", icon=viser.Icon.LOCK_OPEN)
                self.lock_button = gui.add_button("Lock (viewer)", icon=viser.Icon.LOCK, visible=False)
            self.unlock_button.on_click(self._on_unlock)
            self.token_field.on_update(self._on_token_typed)
            self.lock_button.on_click(self._on_lock)

        with gui.add_folder("Flight", order=0):
            self.status = gui.add_markdown(self._status_text(snap))
            for spec in PARAM_SPECS:
                if is_switch(spec):
                    h = gui.add_checkbox(switch_label(spec.name, observer_flown(source)),
                                         initial_value=bool(snap.gains.get(spec.name, spec.default)),
                                         hint=spec.description, disabled=not self.unlocked)
                    self._watch_gain(h, spec)
            self.pause_button = gui.add_button("Resume" if snap.paused else "Pause", icon=viser.Icon.PLAYER_PAUSE,
                                               disabled=not self.unlocked)
            self.pause_button.on_click(self._guarded(lambda: source.set_paused(not source.snapshot().paused)))
            self.reset_button = gui.add_button("Reset flight", color="red", icon=viser.Icon.REFRESH,
                                               disabled=not self.unlocked)
            self.reset_button.on_click(self._guarded(source.reset))
            self.inputs += [self.pause_button, self.reset_button]

        with gui.add_folder("Gains", order=2, expand_by_default=False):
            for spec in PARAM_SPECS:
                if is_switch(spec):
                    continue
                value = float(snap.gains.get(spec.name, spec.default))
                h = gui.add_slider(slider_label(spec), min=spec.min, max=spec.max,
                                   step=1.0 if spec.integer else spec.step,
                                   initial_value=min(max(value, spec.min), spec.max), hint=spec.description,
                                   disabled=not self.unlocked)
                self._watch_gain(h, spec)

        w = snap.wind
        is_sim = source.source == "sim"
        with gui.add_folder("Wind (simulator)", order=3, expand_by_default=False, visible=is_sim):
            self.wind_speed = gui.add_slider("mean speed [m/s]", min=0.0, max=wind_spec.WIND_SPEED_MAX_M_S, step=0.1,
                                             initial_value=_clamp(w.speed_m_s, 0.0, wind_spec.WIND_SPEED_MAX_M_S))
            self.wind_gust = gui.add_slider("gust [m/s]", min=0.0, max=wind_spec.GUST_MAX_M_S, step=0.1,
                                            initial_value=_clamp(w.gust_m_s, 0.0, wind_spec.GUST_MAX_M_S))
            self.wind_from = gui.add_slider("from [deg]", min=wind_spec.FROM_DEG_MIN, max=wind_spec.FROM_DEG_MAX,
                                            step=1.0, initial_value=(w.from_deg or 0.0) % 360.0,
                                            hint="bearing the wind comes FROM (0 = north, 90 = east)")
            self.wind_model = gui.add_dropdown("model", wind_spec.MODELS,
                                               initial_value=w.model if w.model in wind_spec.MODELS else wind_spec.MODELS[0])
            self.wind_text = gui.add_markdown(self._wind_text(snap))
        for h in (self.wind_speed, self.wind_gust, self.wind_from, self.wind_model):
            h.on_update(self._on_wind)
            h.disabled = not self.unlocked
            self.inputs.append(h)
        self._wind_seen = self._wind_tuple(snap)
        self._status_seen = ""
        if self.logged_in:
            self._set_unlocked(True)  # hides the token field; the role line says why
            source.note("viser_unlock", None, {"by": "page login"}, who=self.who)

    # -- operator / viewer -----------------------------------------------------------
    def _role_text(self) -> str:
        if self.unlocked and self.logged_in:
            return "**operator** (logged in on the page): controls unlocked"
        if self.unlocked:
            return "**operator**: controls unlocked in this tab"
        return "**viewer** (read-only): type the operator token to act"

    def _set_unlocked(self, unlocked: bool) -> None:
        self.unlocked = unlocked
        for h in self.inputs:
            h.disabled = not unlocked
        if self._check_token is not None:
            self.role_text.content = self._role_text()
            self.unlock_button.visible = self.token_field.visible = not unlocked
            self.lock_button.visible = unlocked

    def _try_token(self, event: viser.GuiEvent, token: str) -> None:
        if self.unlocked or not token:
            return
        now = time.monotonic()
        with self._lock:
            if now - self._last_try < UNLOCK_RETRY_S:
                return
            self._last_try = now
        if self._check_token(token):
            self._set_unlocked(True)
            self.token_field.value = ""  # echo: client None, ignored
            self.source.note("viser_unlock", None, None, who=self.who)
        elif event.client is not None:
            event.client.add_notification(title="Wrong operator token", body="the controls stay read-only",
                                          auto_close_seconds=6.0, color="red")

    def _on_token_typed(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        token = str(self.token_field.value).strip()
        if self._check_token is not None and len(token) >= 16 and self._check_token(token):
            self._try_token(event, token)  # a pasted token unlocks at once; typing needs the button

    def _on_unlock(self, event: viser.GuiEvent) -> None:
        if event.client is not None:
            self._try_token(event, str(self.token_field.value).strip())

    def _on_lock(self, event: viser.GuiEvent) -> None:
        if event.client is not None and self._check_token is not None:
            self.logged_in = False
            self._set_unlocked(False)

    def _refuse_viewer(self, event: viser.GuiEvent, what: str) -> None:
        log.warning("viser: a viewer tab (%s) tried to change %s: refused", self.who, what)
        now = time.monotonic()
        if now - self._last_refusal_noted >= 5.0:  # journal, at most every 5 s per tab
            self._last_refusal_noted = now
            self.source.note("refused", None, {"request": f"viser {what}"},
                             who=self.who.replace("operator@", "viewer@", 1))
        if event.client is not None:
            event.client.add_notification(title=f"Read-only: {what}", body="enter the operator token to act",
                                          auto_close_seconds=6.0, color="yellow")
        self._seen.clear()  # put the controls back to what the source really has
        self._wind_seen = None
        self.sync(self.source.snapshot())

    # -- browser → source -----------------------------------------------------
    def _watch_gain(self, handle, spec: ParamSpec) -> None:
        self.controls[spec.name] = handle
        self.inputs.append(handle)

        def on_update(event: viser.GuiEvent) -> None:
            if event.client is None:  # our own sync wrote it: not an operator's change
                return
            value = float(handle.value)
            self._apply(event, lambda: self.source.set_gains({spec.name: value}), spec.name)
        handle.on_update(on_update)

    def _on_wind(self, event: viser.GuiEvent) -> None:
        if event.client is None:
            return
        wind = WindSettings(speed_m_s=float(self.wind_speed.value), gust_m_s=float(self.wind_gust.value),
                            from_deg=float(self.wind_from.value), model=str(self.wind_model.value))
        self._apply(event, lambda: self.source.set_wind(wind), "wind")

    def _guarded(self, action: Callable[[], object]) -> Callable[[viser.GuiEvent], None]:
        def on_click(event: viser.GuiEvent) -> None:
            self._apply(event, action, "command")
        return on_click

    def _apply(self, event: viser.GuiEvent, action: Callable[[], object], what: str) -> None:
        if not self.unlocked:  # the server decides, whatever the browser shows or sends
            self._refuse_viewer(event, what)
            return
        try:
            with acting_as(self.who):
                action()
        except REFUSALS as exc:
            log.info("panel change refused (%s): %s", what, exc)
            if event.client is not None:
                event.client.add_notification(title=f"Refused: {what}", body=str(exc), auto_close_seconds=8.0,
                                              color="red")
            self._seen.clear()  # put the controls back to what the source really has
            self._wind_seen = None
            self.sync(self.source.snapshot())

    # -- source → controls ------------------------------------------------------
    def sync(self, snap: Snapshot) -> None:
        for name, handle in self.controls.items():
            value = snap.gains.get(name)
            if value is None or self._seen.get(name) == value:
                continue
            self._seen[name] = value
            shown = bool(value) if isinstance(handle, viser.GuiCheckboxHandle) else float(value)
            if handle.value != shown:
                handle.value = shown  # echo: its callback sees client None and returns
        label = "Resume" if snap.paused else "Pause"
        if self.pause_button.label != label:
            self.pause_button.label = label
        wind = self._wind_tuple(snap)
        if wind != self._wind_seen:
            self._wind_seen = wind
            model, speed, gust, from_deg = wind
            for h, v in ((self.wind_speed, speed), (self.wind_gust, gust), (self.wind_from, from_deg),
                         (self.wind_model, model)):
                if v is not None and h.value != v:
                    h.value = v
            self.wind_text.content = self._wind_text(snap)
        text = self._status_text(snap)
        if text != self._status_seen:
            self._status_seen = text
            self.status.content = text

    @staticmethod
    def _wind_tuple(snap: Snapshot):
        w = snap.wind
        return (w.model, w.speed_m_s, w.gust_m_s, None if w.from_deg is None else w.from_deg % 360.0)

    @staticmethod
    def _wind_text(snap: Snapshot) -> str:
        w = snap.wind
        if w.speed_m_s is None:
            return "wind settings: not available for this source"
        return (f"set: **{kmh(w.speed_m_s):.0f} km/h** from **{(w.from_deg or 0.0) % 360:03.0f}°**, "
                f"gust {kmh(w.gust_m_s or 0.0):.0f} km/h, {w.model}")

    @staticmethod
    def _status_text(snap: Snapshot) -> str:
        comp = "**ON**" if snap.compensation else "**OFF** (PID baseline)"
        at = snap.session_t_s  # a replay: where in the recording, which goes on across a reset while t restarts
        lines = [f"source **{snap.source}** · t {snap.t_s:.0f} s"
                 + (f" (recording {at:.0f} s)" if at is not None and abs(at - snap.t_s) > 0.05 else "")
                 + (f" · recorded loop {snap.loop_hz:.0f} Hz" if snap.source == "replay"  # the record's, not ours
                    else f" · loop {snap.loop_hz:.0f} Hz") + (" · **PAUSED**" if snap.paused else ""),
                 f"compensation {comp}"]
        if snap.source == "replay":  # recorded gains; a control whose gain the record lacks is not updated
            missing = [p.name for p in PARAM_SPECS if p.name not in snap.gains]
            if missing:
                lines.append(f"not in this record (controls not updated): {', '.join(missing)}")
        lines += [f"⚠ {a}" for a in snap.alerts[-3:]]
        return "  \n".join(lines)


def _clamp(v, lo: float, hi: float) -> float:
    if v is None or not math.isfinite(v):
        return lo
    return min(max(float(v), lo), hi)
