"""Which telemetry the vehicle streams, at what rate, and on which physics tick each message is due.

Default rates are ``STREAMS`` (PX4 flavour; an ArduPilot vehicle streams nothing until asked:
``on_request_only``); MAV_CMD_SET_MESSAGE_INTERVAL changes them per message.
DEBUG_VECT (GG_DHAT and GG_DTRUE) follows ATTITUDE's rate unless it is set on its own.
HEARTBEAT is not a stream: it is fixed at 1 Hz.
"""
from __future__ import annotations

from app.vehicles.mavlink_common import mavlink

# MAVLink message ids (pymavlink's)
HEARTBEAT, SYS_STATUS = mavlink.MAVLINK_MSG_ID_HEARTBEAT, mavlink.MAVLINK_MSG_ID_SYS_STATUS
SYSTEM_TIME, GPS_RAW_INT = mavlink.MAVLINK_MSG_ID_SYSTEM_TIME, mavlink.MAVLINK_MSG_ID_GPS_RAW_INT
ATTITUDE, ATTITUDE_QUATERNION = mavlink.MAVLINK_MSG_ID_ATTITUDE, mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION
LOCAL_POSITION_NED = mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED
GLOBAL_POSITION_INT = mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
SERVO_OUTPUT_RAW, VFR_HUD = mavlink.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW, mavlink.MAVLINK_MSG_ID_VFR_HUD
ATTITUDE_TARGET = mavlink.MAVLINK_MSG_ID_ATTITUDE_TARGET
POSITION_TARGET_LOCAL_NED = mavlink.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED
BATTERY_STATUS, AUTOPILOT_VERSION = mavlink.MAVLINK_MSG_ID_BATTERY_STATUS, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION
HOME_POSITION, MESSAGE_INTERVAL = mavlink.MAVLINK_MSG_ID_HOME_POSITION, mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL
EXTENDED_SYS_STATE, DEBUG_VECT = mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, mavlink.MAVLINK_MSG_ID_DEBUG_VECT
ACTUATOR_OUTPUT_STATUS = mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS
PARAM_VALUE = mavlink.MAVLINK_MSG_ID_PARAM_VALUE
WIND_COV = mavlink.MAVLINK_MSG_ID_WIND_COV  # the translational observer's wind estimate (as PX4 sends its EKF's)
WIND = mavlink.MAVLINK_MSG_ID_WIND  # ArduPilot's own wind message (ardupilotmega dialect)
MISSION_CURRENT = mavlink.MAVLINK_MSG_ID_MISSION_CURRENT  # a stream on ArduPilot only when asked; PX4's: ``mission``

# streamed messages: id -> default rate (Hz; 0 = off until requested)
STREAMS: dict[int, float] = {
    SYS_STATUS: 1.0, SYSTEM_TIME: 1.0, GPS_RAW_INT: 5.0,
    ATTITUDE: 50.0, ATTITUDE_QUATERNION: 50.0, LOCAL_POSITION_NED: 30.0, GLOBAL_POSITION_INT: 10.0,
    SERVO_OUTPUT_RAW: 50.0, VFR_HUD: 4.0, ATTITUDE_TARGET: 50.0, POSITION_TARGET_LOCAL_NED: 10.0,
    BATTERY_STATUS: 1.0, HOME_POSITION: 0.2, EXTENDED_SYS_STATE: 1.0, DEBUG_VECT: 50.0,
    ACTUATOR_OUTPUT_STATUS: 0.0, WIND_COV: 2.0, WIND: 0.0, MISSION_CURRENT: 0.0,
}
# the order inside one tick: actuator outputs and targets before the attitude they produced
STREAM_ORDER = (SERVO_OUTPUT_RAW, ACTUATOR_OUTPUT_STATUS, ATTITUDE_TARGET, ATTITUDE, ATTITUDE_QUATERNION,
                DEBUG_VECT, LOCAL_POSITION_NED, POSITION_TARGET_LOCAL_NED, GLOBAL_POSITION_INT, GPS_RAW_INT,
                VFR_HUD, SYS_STATUS, BATTERY_STATUS, EXTENDED_SYS_STATE, SYSTEM_TIME, HOME_POSITION, WIND_COV, WIND,
                MISSION_CURRENT)


class StreamSchedule:
    """The period of every stream in physics ticks (0 = off): STREAMS' rates unless an interval was set."""

    def __init__(self, rate_hz: float, on_request_only: bool = False) -> None:
        self.rate_hz = rate_hz
        self.defaults_hz = {k: 0.0 for k in STREAMS} if on_request_only else dict(STREAMS)
        self.dt_s = 1.0 / rate_hz
        self._intervals_us: dict[int, float] = {}  # explicit SET_MESSAGE_INTERVAL values
        self.period_ticks: dict[int, int] = {}
        self._recompute_periods()

    def set_interval_us(self, msg_id: int, interval_us: float) -> None:
        """As MAV_CMD_SET_MESSAGE_INTERVAL param2: 0 = back to the default rate, -1 = off, > 0 = µs."""
        if interval_us == 0:
            self._intervals_us.pop(msg_id, None)
        else:
            self._intervals_us[msg_id] = float(interval_us)
        self._recompute_periods()

    def interval_us(self, msg_id: int) -> int:
        """The interval MESSAGE_INTERVAL reports for a stream: µs, -1 when it is off."""
        period = self.period_ticks.get(msg_id, 0)
        return -1 if period == 0 else int(round(period * self.dt_s * 1e6))

    def _recompute_periods(self) -> None:
        periods = {}
        for msg_id, hz in self.defaults_hz.items():
            interval = self._intervals_us.get(msg_id)
            if interval is None and msg_id == DEBUG_VECT:
                interval = self._intervals_us.get(ATTITUDE)
                if interval is None:
                    hz = self.defaults_hz[ATTITUDE]
            if interval is None:
                periods[msg_id] = 0 if hz <= 0 else max(1, int(round(self.rate_hz / hz)))
            elif interval < 0:
                periods[msg_id] = 0
            else:
                periods[msg_id] = max(1, int(round(interval * 1e-6 * self.rate_hz)))
        self.period_ticks = periods
