"""The compiled linear algebra of the command step (qpik.compiled.solve) against NumPy's."""

from __future__ import annotations

import numpy as np
import pytest

import qpik
from qpik.compiled import solve

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


@pytest.mark.parametrize("n", [0, 1, 2, 3, 6, 7, 12])
def test_cholesky_solve_is_numpys_solve(n):
    rng = np.random.default_rng(n)
    M = rng.normal(size=(n + 3, n))
    G, r = M.T @ M + 1e-3 * np.eye(n), rng.normal(size=n)
    x, F = r.copy(), G.copy()
    assert solve.cholesky_solve(F, x)
    expected = np.linalg.solve(G, r) if n else r
    np.testing.assert_allclose(x, expected, rtol=1e-12, atol=1e-12 * np.abs(r).max(initial=0))
    L = np.tril(F, -1) + np.diag(1.0 / np.diag(F))  # the factor, its diagonal held inverted
    np.testing.assert_allclose(L @ L.T, G, rtol=1e-12, atol=1e-12 * np.abs(G).max(initial=0))


@pytest.mark.parametrize(
    "G",
    [
        -np.eye(3),
        np.diag([1.0, 0.0, 1.0]),
        np.array([[1.0, 2.0], [2.0, 1.0]]),
        np.diag([1, np.nan]),
    ],
)
def test_cholesky_solve_refuses_a_matrix_that_is_not_positive_definite(G):
    assert not solve.cholesky_solve(G.copy(), np.ones(len(G)))


@pytest.mark.parametrize(("m", "n"), [(3, 6), (6, 6), (9, 6), (12, 7)])
@pytest.mark.parametrize("uniform", [True, False])
def test_closed_form_is_the_damped_least_squares_minimiser(m, n, uniform):
    rng = np.random.default_rng(10 * m + n)
    A, b = rng.normal(size=(m, n)), rng.normal(size=m)
    lam2 = 1e-3
    diag = np.full(n, lam2) if uniform else rng.uniform(1e-3, 1.0, n)
    x, work = np.empty(n), np.empty(4 * max(m, n) ** 2 + 4 * max(m, n))
    assert solve.closed_form(A, b, diag, uniform, lam2, x, work)
    expected = np.linalg.solve(A.T @ A + np.diag(diag), A.T @ b)
    np.testing.assert_allclose(x, expected, rtol=1e-11, atol=1e-12)
