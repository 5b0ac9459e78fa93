"""``gustguard vehicle``: a simulated Pixhawk that runs the paper's algorithm on board.

The plant is ``sim/`` (with its flat ground, ``sim/ground.py``), the firmware is
``app.control.firmware.FlightController``, and the vehicle speaks standard MAVLink 2 as
system 1 / component 1, a PX4- or ArduPilot-flavoured quadrotor (``--autopilot``), so that off-the-shelf ground software
(pymavlink, MAVProxy, MAVSDK) and the gustguard dashboard can fly and watch it.

What it sends and answers: ``streams.STREAMS`` (rates), ``inbound.handle_message`` and
``commands.HANDLERS``. SYS_STATUS.errors_comm counts malformed or dropped incoming
messages, errors_count1 physics ticks skipped (overruns), errors_count2 messages whose
handling failed.

Modules:
- ``vehicle``: ``MavlinkVehicle`` — the flight and I/O threads, one control tick, the land
  detector, auto-disarm and the battery's warnings
- ``flight_modes``: its flight modes and arming (``FlightModes``, a part of ``MavlinkVehicle``)
- ``output``: what it sends (queued, held back, sent late), its STATUSTEXTs and clocks (``VehicleOutput``, a part
  of ``MavlinkVehicle``)
- ``host``: ``VehicleHost``, the vehicle as the modules below see it (a Protocol: they never import ``vehicle``)
- ``config``: ``VehicleConfig``; home and the envelope (altitude and range limits)
- ``flavour``: what it shows and accepts as an ArduPilot (ArduCopter) vehicle rather than PX4
- ``frame``: the motor layout it reports (FRAME_* / CA_ROTOR*) and mixes for
- ``guidance``: the flight mode → the firmware's setpoint, every tick
- ``inbound``: where each incoming message goes; MAVFTP, TIMESYNC and PING replies
- ``mission``: the mission protocol, flying it in AUTO.MISSION / AUTO, the distance-triggered camera
- ``commands``: COMMAND_LONG / COMMAND_INT (and SET_MODE) → COMMAND_ACK
- ``params``: the GG_* parameter protocol
- ``offboard``: SET_POSITION_TARGET_LOCAL_NED / SET_ATTITUDE_TARGET checked → offboard setpoint
- ``failsafe``: GCS heartbeat loss and offboard setpoint loss
- ``battery``: the 4S LiPo model
- ``streams``: which telemetry is streamed at what rate (SET_MESSAGE_INTERVAL)
- ``telemetry``: each streamed message built from the vehicle's state
- ``statustext``: STATUSTEXT encoding (ASCII, chunks) and its repeat limit
- ``cli``: ``gustguard vehicle`` (also ``python -m app.vehicles.mavlink_vehicle``)
"""
