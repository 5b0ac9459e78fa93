"""The live flight the dashboard shows: the source protocol (``source``), the immutable snapshot
every consumer reads (``snapshot``), the real-time loop on the built-in simulator (``flight``),
the holder of the active source (``holder``) and the Docker demo's survey (``demo_survey``)."""
