"""The parameter protocol: the gains of ``app.control.params`` as MAVLink parameters (GG_*).

Every parameter is a REAL32; PARAM_SET takes any param_type with C-cast semantics
(PARAM_ENCODE_C_CAST: the float is the value). PARAM_REQUEST_LIST is answered
PARAMS_PER_10MS at a time; PARAM_SET is checked against the gain limits (``updated_gains``)
and answered with the value that holds. A stock vehicle (``VehicleConfig.stock``) has none
of these parameters.
"""
from __future__ import annotations

from typing import Optional

from app.control.params import PARAM_SPECS, SPEC_BY_MAVLINK_ID, Gains, ParamError, ParamSpec, updated_gains
from app.vehicles.mavlink_common import mavlink
from app.vehicles.mavlink_vehicle.host import VehicleHost
from app.vehicles.mavlink_vehicle.statustext import SEV_WARNING

PARAMS_PER_10MS = 5


def param_value_message(spec: ParamSpec, gains: Gains):
    idx = PARAM_SPECS.index(spec)
    return mavlink.MAVLink_param_value_message(spec.mavlink_id.encode(), float(gains[spec.name]),
                                               mavlink.MAV_PARAM_TYPE_REAL32, len(PARAM_SPECS), idx)


def param_id(raw) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


class ParamList:
    """An answer to PARAM_REQUEST_LIST under way: the index of the next parameter to send, or None."""

    def __init__(self) -> None:
        self.next_index: Optional[int] = None

    def restart(self) -> None:
        self.next_index = 0  # (re)start the list; a repeat does not duplicate it

    def take_batch(self) -> tuple[ParamSpec, ...]:
        """The next PARAMS_PER_10MS parameters to send (none when the list is done)."""
        i = self.next_index
        if i is None:
            return ()
        batch = PARAM_SPECS[i:i + PARAMS_PER_10MS]
        i += PARAMS_PER_10MS
        self.next_index = i if i < len(PARAM_SPECS) else None
        return batch


def handle_param_read(v: VehicleHost, msg) -> None:
    """PARAM_REQUEST_READ by index (param_index >= 0) or by id."""
    if msg.param_index >= 0:
        if msg.param_index < len(PARAM_SPECS):
            v.queue_out([param_value_message(PARAM_SPECS[msg.param_index], v.gains)])
        else:
            v.statustext(f"no parameter index {msg.param_index}", SEV_WARNING, key="pidx")
        return
    pid = param_id(msg.param_id)
    spec = SPEC_BY_MAVLINK_ID.get(pid)
    if spec is None:
        v.statustext(f"unknown parameter {pid}", SEV_WARNING, key="punk:" + pid)
        return
    v.queue_out([param_value_message(spec, v.gains)])


def handle_param_set(v: VehicleHost, msg) -> None:
    pid = param_id(msg.param_id)
    spec = SPEC_BY_MAVLINK_ID.get(pid)
    if spec is None:
        v.statustext(f"PARAM_SET refused: unknown parameter {pid}", SEV_WARNING, key="punk:" + pid)
        return
    value = msg.param_value  # any param_type: C-cast semantics (PARAM_ENCODE_C_CAST), the float is the value
    try:
        new = updated_gains(v.gains, {spec.name: value})
    except ParamError as exc:
        v.statustext(f"PARAM_SET {pid} refused: {exc}", SEV_WARNING, key="pset:" + pid)
        v.queue_out([param_value_message(spec, v.gains)])  # echo the value that stays
        return
    v.fc.set_gains(new)
    v.gains = v.fc.gains
    v.queue_out([param_value_message(spec, v.gains)])
    v.log(f"param {pid} = {v.gains[spec.name]:g}")
