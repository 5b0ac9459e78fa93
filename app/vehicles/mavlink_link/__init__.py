"""The dashboard on a real MAVLink link: ``source.MavlinkSource`` is the FlightSource for
``gustguard serve --source mavlink --mavlink CONNECTION``.

One I/O thread (``MavlinkIO``) owns the connection: it parses telemetry, keeps the link
state and publishes an immutable ``Snapshot`` after every batch of messages. Callers only
read that snapshot (never blocking) or queue requests. ``set_gains``/``set_compensation``
send PARAM_SET and return only what the vehicle *confirmed* with PARAM_VALUE.

Link state (``snapshot().link["state"]``):
- ``lost``: no vehicle heartbeat for ``lost_after_s`` (3 s = three missed 1 Hz heartbeats),
  or none yet (``ever_connected`` False). The source keeps listening: reconnection is automatic.
- ``reconnecting``: heartbeats again, synchronising (parameters being read back).
- ``connected``: heartbeats within ``lost_after_s`` and synchronised.

Against a vehicle that runs gustguard on board (``GG_*`` parameters, ``DEBUG_VECT GG_DHAT``)
the estimate is the on-board one (``estimate_origin="onboard"``) and ``GG_DTRUE`` is the
disturbance. Against stock PX4/ArduPilot a ground-side DHGO runs on the telemetry stream
(``estimate_origin="ground"``), with the applied input modelled from SERVO_OUTPUT_RAW
(motor PWM → thrust → torque with the frame geometry the vehicle reports: ArduPilot
FRAME_CLASS/FRAME_TYPE or PX4 CA_ROTOR*, ``app.vehicles.frames``; an unknown frame gets no estimate) or, without actuator outputs,
from ATTITUDE_TARGET through a nominal attitude loop.

Modules:
- ``source``: ``MavlinkSource`` — its state, the FlightSource API (what callers call) and the publishing
- ``inbound``: the I/O thread's handling of each message (a handler per message id)
- ``upkeep``: the I/O thread's periodic work: heartbeat, link loss, the reconnect handshake, telemetry requests
- ``host``: ``SourceHost``, the source as ``actions``, ``mission`` and ``snapshot`` see it (a Protocol: they
  never import ``source``)
- ``link_state``: which vehicle is followed, lost/reconnecting/connected, packet loss and rates
- ``params``: the vehicle's GG_* parameters, PARAM_SET until confirmed, the confirmed gains
- ``replies``: callers waiting for PARAM_VALUE / COMMAND_ACK
- ``actions``: arm, mode, takeoff, land, RTL done the way the followed autopilot (PX4 / ArduPilot,
  ``app.vehicles.modes``) needs them, each confirmed by the vehicle's heartbeat
- ``mission``: the live survey as a MAVLink mission (start_mission / abort_mission / mission_photos);
  ``mission_progress`` following it (status, photos, done, the read-back after a reconnection),
  ``mission_transfer`` its protocol, ``mission_readback`` the read-back check, ``mission_photos`` where each
  photo was taken
- ``ground_estimator``: the ground-side DHGO for stock vehicles
- ``telemetry``: message fields → values (estimator inputs, texts, STATUSTEXT chunks)
- ``snapshot``: the ``Snapshot`` assembled from all of the above
"""
