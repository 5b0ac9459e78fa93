"""The firmware's per-tick maths as numba kernels: pure functions over float64 arrays.

``layout`` names the slots of the controller's state vector ``x`` and parameter vector ``p``;
``observer`` holds the axis observers (DHGO, boundary-layer DHGO, ESO, lag-learning DHGO);
``loops`` the attitude and position loops, the mixer, the hand-over, the blend and slew and the
wind estimate; ``tick`` composes one control tick, and ``tick_lanes`` the same tick of four
vehicles at once (sim/lanes.py) on its common path. ``app.control.firmware.FlightController`` is
the Python configuration, parameter and fault boundary around them; the headless flight loop
(``app.headless.fly``) calls the same ``tick`` from compiled code, the sweep's lanes loop
(``app.headless.lanes_loop``) ``tick_lanes``. The kernels are written without branches on values
(``select``, masks, ``min``/``max``) so that one copy compiles for both.
"""
