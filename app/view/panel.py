"""The viser tuning panel: compensation switch, gain sliders built from PARAM_SPECS, simulator
wind controls, pause and reset. Every change goes through the FlightSource; changes made
elsewhere (the HTTP API) are copied back into the controls by ``sync``.

Echo guard: assigning ``handle.value`` from Python runs the ``on_update`` callbacks in the
assigning thread with ``event.client is None`` (notes/viser.md §4); those are ignored, so only a
browser's change reaches the source. ``sync`` only writes a control when the source's value
changed since it last looked, so it never fights an operator's drag in flight.
"""
from __future__ import annotations

import logging
import math
from typing import Callable

import viser

from app import wind_spec
from app.control.params import PARAM_SPECS, ParamSpec
from app.snapshot import Snapshot
from app.source import FlightSource, NotSupported, SourceUnavailable, WindSettings
from app.view.units import kmh

log = logging.getLogger(__name__)
REFUSALS = (ValueError, NotSupported, SourceUnavailable, TimeoutError)  # ParamError is a ValueError


def is_switch(spec: ParamSpec) -> bool:
    return spec.integer and spec.min == 0 and spec.max == 1


def slider_label(spec: ParamSpec) -> str:
    return f"{spec.name} [{spec.unit}]" if spec.unit else spec.name


class ControlPanel:
    def __init__(self, server: viser.ViserServer, source: FlightSource) -> None:
        self.source = source
        gui = server.gui
        snap = source.snapshot()
        self._seen: dict[str, object] = {}
        self.controls: dict[str, object] = {}  # gain name → checkbox or slider

        with gui.add_folder("Flight", order=0):
            self.status = gui.add_markdown(self._status_text(snap))
            for spec in PARAM_SPECS:
                if is_switch(spec):
                    h = gui.add_checkbox("Compensation (DHGO)" if spec.name == "comp_en" else spec.name,
                                         initial_value=bool(snap.gains.get(spec.name, spec.default)),
                                         hint=spec.description)
                    self._watch_gain(h, spec)
            self.pause_button = gui.add_button("Resume" if snap.paused else "Pause", icon=viser.Icon.PLAYER_PAUSE)
            self.pause_button.on_click(self._guarded(lambda: source.set_paused(not source.snapshot().paused)))
            self.reset_button = gui.add_button("Reset flight", color="red", icon=viser.Icon.REFRESH)
            self.reset_button.on_click(self._guarded(source.reset))

        with gui.add_folder("Gains", order=2, expand_by_default=False):
            for spec in PARAM_SPECS:
                if is_switch(spec):
                    continue
                value = float(snap.gains.get(spec.name, spec.default))
                h = gui.add_slider(slider_label(spec), min=spec.min, max=spec.max,
                                   step=1.0 if spec.integer else spec.step,
                                   initial_value=min(max(value, spec.min), spec.max), hint=spec.description)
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
        self._wind_seen = self._wind_tuple(snap)
        self._status_seen = ""

    # -- browser → source -----------------------------------------------------
    def _watch_gain(self, handle, spec: ParamSpec) -> None:
        self.controls[spec.name] = handle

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
        try:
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
        lines = [f"source **{snap.source}** · t {snap.t_s:.0f} s · loop {snap.loop_hz:.0f} Hz"
                 + (" · **PAUSED**" if snap.paused else ""),
                 f"compensation {comp}"]
        lines += [f"⚠ {a}" for a in snap.alerts[-3:]]
        return "  \n".join(lines)


def _clamp(v, lo: float, hi: float) -> float:
    if v is None or not math.isfinite(v):
        return lo
    return min(max(float(v), lo), hi)
