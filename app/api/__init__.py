"""The HTTP/WebSocket API of the dashboard: thin routers that validate, call the FlightSource, return."""
