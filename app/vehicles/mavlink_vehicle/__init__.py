"""``gustguard vehicle``: a simulated Pixhawk that runs the paper's algorithm on board.

The plant is ``sim/`` (plus a flat ground, ``app/vehicles/ground.py``), the firmware is
``app.control.firmware.FlightController``, and the vehicle speaks standard MAVLink 2 as
system 1 / component 1, a PX4-flavoured quadrotor, so that off-the-shelf ground software
(pymavlink, MAVProxy, MAVSDK) and the gustguard dashboard can fly and watch it.

SYS_STATUS.errors_comm counts malformed or dropped incoming messages, errors_count1 physics
ticks skipped (overruns), errors_count2 messages whose handling failed.

Modules:
- ``config``: ``VehicleConfig``, home and the envelope (altitude and range limits)
- ``vehicle``: ``MavlinkVehicle``, the flight controller itself
- ``cli``: ``gustguard vehicle`` (and ``python -m app.vehicles.mavlink_vehicle``)
"""
