"""Recording and replay: the flight recorder's files (``recorder``), the dashboard's recording
service (``service``) and a recorded flight replayed as a read-only source (``replay``)."""
