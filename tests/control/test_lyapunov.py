"""S∞ of the observer Lyapunov equation against the paper's eq. 12."""
import numpy as np
import pytest

from app.control.lyapunov import chain_matrices, correction_gain, s_infinity


@pytest.mark.parametrize("h", [1.5, 10.0, 30.0, 60.0])
def test_s_infinity_equals_paper_eq12(h):
    expected = np.array([[1 / h, -1 / h**2], [-1 / h**2, 2 / h**3]])
    np.testing.assert_allclose(s_infinity(h, 2), expected, rtol=1e-12, atol=0)


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
def test_s_infinity_solves_the_lyapunov_equation_for_any_chain(n):
    h = 7.0
    a0, c = chain_matrices(n)
    s = s_infinity(h, n)
    residual = -h * s - a0.T @ s - s @ a0 + c.T @ c
    assert np.max(np.abs(residual)) < 1e-10
    assert np.all(np.linalg.eigvalsh(s) > 0)  # symmetric positive definite


def test_correction_gain_is_binomial_in_h():
    np.testing.assert_allclose(correction_gain(30.0, 2), [60.0, 900.0], rtol=1e-10)
    np.testing.assert_allclose(correction_gain(2.0, 3), [6.0, 12.0, 8.0], rtol=1e-10)


def test_error_dynamics_poles_are_at_minus_h():
    h = 30.0
    a0, c = chain_matrices(2)
    psi = a0 - np.outer(correction_gain(h, 2), c)
    np.testing.assert_allclose(np.linalg.eigvals(psi), [-h, -h], rtol=1e-6)


def test_non_positive_h_is_refused():
    with pytest.raises(ValueError):
        s_infinity(0.0)
