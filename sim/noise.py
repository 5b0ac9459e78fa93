"""Seeded standard-normal samples handed out a few floats at a time (drawn in numpy blocks)."""
from __future__ import annotations

import numpy as np


class GaussianStream:
    """An endless stream of N(0, 1) rows of ``width`` floats from its own seeded generator."""

    def __init__(self, seed: int, width: int = 1, block_rows: int = 2048) -> None:
        self._seed = seed
        self.width = width
        self._block_rows = block_rows
        self.reset()

    def reset(self) -> None:
        self._rng = np.random.default_rng(self._seed)
        self._rows: list[list[float]] = []
        self._i = 0

    def row(self) -> list[float]:
        """``width`` fresh samples."""
        if self._i >= len(self._rows):
            self._rows = self._rng.standard_normal((self._block_rows, self.width)).tolist()
            self._i = 0
        r = self._rows[self._i]
        self._i += 1
        return r
