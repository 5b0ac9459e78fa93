"""The firmware's per-tick maths as numba kernels: pure functions over float64 arrays.

``layout`` names the slots of the controller's state vector ``x`` and parameter vector ``p``;
``observer`` holds the axis observers (DHGO, boundary-layer DHGO, ESO, lag-learning DHGO);
``loops`` the attitude and position loops, the mixer, the hand-over, the blend and slew and the
wind estimate; ``tick`` composes one control tick. ``app.control.firmware.FlightController`` is
the Python configuration, parameter and fault boundary around them; the headless flight loop
(``app.headless.fly``) calls the same ``tick`` from compiled code.
"""
