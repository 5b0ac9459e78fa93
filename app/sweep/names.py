"""The files ``gustguard sweep --out DIR`` writes (shared by the writer and the dashboard's route,
which must not import matplotlib)."""
SWEEP_JSON = "sweep.json"
PICTURES = ("envelope.png", "stability_map.png", "pid_robustness.png")
