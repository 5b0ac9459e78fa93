"""``gustguard sweep``: Monte Carlo hover flights over wind × gust × turbulence × seeds × (h, c) ×
compensation × baseline gains, on a local process pool or Ray, aggregated per case and drawn.

grid.py (the cases), runner.py (flying them), aggregate.py (median/p90/diverged per case),
robustness.py (each PID case's step overshoot and margins), pictures.py (PNGs), cli.py (the command).
"""
