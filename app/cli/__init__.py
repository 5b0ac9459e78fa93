"""The ``gustguard`` command line: the console script's entry (``console``), the command dispatch
(``main``), ``serve`` and ``margins``, and the ``--plant-*`` options several commands share.
A feature's own command lives with the feature (``app.survey.cli``, ``app.sweep.cli``,
``app.vehicles.mavlink_vehicle.cli``)."""
