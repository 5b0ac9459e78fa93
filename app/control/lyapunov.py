"""S∞ of the high-gain observer (paper eq. 11–12) for a chain of integrators of any length n.

S∞ solves 0 = −h·S − A0ᵀS − S·A0 + CᵀC, with A0 the n×n shift matrix (ones above the
diagonal) and C = (1, 0, …, 0). For n = 2 this is eq. 12, [[1/h, −1/h²], [−1/h², 2/h³]],
and the correction gain S∞⁻¹Cᵀ is (2h, h²); in general it is (C(n,1)h, C(n,2)h², …, hⁿ).
"""
from __future__ import annotations

import numpy as np


def chain_matrices(n: int) -> tuple[np.ndarray, np.ndarray]:
    """A0 (n×n shift) and C (1×n) of the observability canonical form."""
    if n < 1:
        raise ValueError(f"chain length n must be >= 1, got {n}")
    a0 = np.eye(n, k=1)
    c = np.zeros((1, n))
    c[0, 0] = 1.0
    return a0, c


def s_infinity(h: float, n: int = 2) -> np.ndarray:
    """Solve the observer Lyapunov equation for S∞ (symmetric positive definite for h > 0)."""
    if not h > 0:
        raise ValueError(f"high gain h must be > 0, got {h}")
    a0, c = chain_matrices(n)
    a = a0 + 0.5 * h * np.eye(n)  # (A0 + h/2 I)ᵀ S + S (A0 + h/2 I) = CᵀC
    eye = np.eye(n)
    lhs = np.kron(eye, a.T) + np.kron(a.T, eye)  # acts on vec(S), column-major
    rhs = (c.T @ c).reshape(-1, order="F")
    s = np.linalg.solve(lhs, rhs).reshape((n, n), order="F")
    return 0.5 * (s + s.T)


def correction_gain(h: float, n: int = 2) -> np.ndarray:
    """The observer's output-injection gain S∞⁻¹Cᵀ (a vector of length n)."""
    _, c = chain_matrices(n)
    return np.linalg.solve(s_infinity(h, n), c.T).ravel()
