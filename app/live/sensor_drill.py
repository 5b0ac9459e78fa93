"""The sensor-fault drill of the built-in simulator's loop: one measurement field replaced, as a broken
sensor would, for a while; the firmware's own fault handling does the rest."""
from __future__ import annotations

FAULT_FIELDS = ("roll_rad", "pitch_rad", "yaw_rad", "rate_p_rad_s", "rate_q_rad_s", "rate_r_rad_s",
                "pos_n_m", "pos_e_m", "pos_d_m", "vel_n_m_s", "vel_e_m_s", "vel_d_m_s")


class SensorFaultDrill:
    """Mixed into SimFlightLoop: it provides ``_call``, ``config`` and ``_fault`` (None, or (measurement
    field, value, ticks left)); its tick gives ``_faulty_measurement`` to the tick driver as the
    measurement override while ``_fault`` is set."""

    def inject_sensor_fault(self, field: str, value: float, duration_s: float = 0.05) -> None:
        """Test/drill hook: replace one measurement field (e.g. ``roll_rad``) with ``value`` (NaN,
        inf, absurd) for ``duration_s`` of simulated time, as a broken sensor would. The
        firmware's own fault handling does the rest (baseline control, estimator reset, alert)."""
        if field not in FAULT_FIELDS:
            raise ValueError(f"unknown sensor field {field!r}; one of {', '.join(FAULT_FIELDS)}")
        if not 0.0 < duration_s <= 10.0:
            raise ValueError(f"duration_s must be in (0, 10], got {duration_s!r}")
        ticks = max(1, int(round(duration_s * self.config.rate_hz)))

        def apply() -> None:
            self._fault = (field, float(value), ticks)
        self._call(apply)

    def _faulty_measurement(self, m):
        """The measurement with the injected field's value (inject_sensor_fault), for one tick."""
        field, value, left = self._fault
        self._fault = (field, value, left - 1) if left > 1 else None
        return m._replace(**{field: value})
