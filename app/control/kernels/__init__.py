"""The firmware's per-tick maths as numba kernels: pure functions over float64 arrays.

``layout`` names the slots of the controller's state vector ``x`` and parameter vector ``p``;
``observer`` holds the axis observers (DHGO, boundary-layer DHGO, ESO, lag-learning DHGO) and
``indi`` INDI's filters; ``loops`` the attitude and position loops and the hand-over; ``euler`` the
attitude's trigonometry, ``mixing`` the mixer, ``fades`` the compensation blend and the gain slew,
``wind_force`` the applied specific force and the wind reading's drag inversion; ``tick`` composes
one control tick, and ``tick_lanes`` the same tick of four
vehicles at once (sim/lanes.py) on its common path. ``app.control.firmware.FlightController`` is
the Python configuration, parameter and fault boundary around them; the headless flight loop
(``app.headless.fly``) calls the same ``tick`` from compiled code, the sweep's lanes loop
(``app.headless.lanes_loop``) ``tick_lanes``. The kernels are written without branches on values
(``select``, masks, ``min``/``max``) so that one copy compiles for both.
"""
