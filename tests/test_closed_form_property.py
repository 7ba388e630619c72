"""Property tests (hypothesis): the closed form is the minimiser, for any A, b, λ."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import qpik
from qpik.backends.closed_form import dls_normal, dls_tall, solve_unconstrained

# Entries 0 or 1e-6 ≤ |a| ≤ 10: Jacobian-like magnitudes (below ~1e-154 qpik deliberately
# treats a singular value as zero, unlike numpy's purely relative cutoff).
finite = st.one_of(st.just(0.0), st.floats(1e-6, 10.0), st.floats(-10.0, -1e-6))


@st.composite
def problems(draw):
    m = draw(st.integers(1, 8))
    n = draw(st.integers(1, 8))
    A = draw(arrays(float, (m, n), elements=finite))
    b = draw(arrays(float, m, elements=finite))
    lam = draw(st.floats(1e-3, 2.0))
    return A, b, lam


def as_problem(A, b, lam2=0.0):
    P = qpik.Problem(*A.shape)
    P.A[:], P.b[:], P.diag[:] = A, b, lam2
    return P


@settings(max_examples=300, deadline=None, derandomize=True)
@given(problems())
def test_dls_paths_agree_and_minimise(data):
    A, b, lam = data
    P = as_problem(A, b, lam**2)
    x = solve_unconstrained(P)
    U, sv, Vt = np.linalg.svd(A, full_matrices=False)
    ref = Vt.T @ (sv / (sv**2 + lam**2) * (U.T @ b))  # the stable reference
    # The normal equations lose cond = (σ_max² + λ²)/λ² digits' worth of rounding.
    cond = (sv.max() ** 2 + lam**2) / lam**2
    tol = 1e-14 * cond * (1.0 + np.abs(b).max() / lam)
    np.testing.assert_allclose(x, ref, atol=tol)
    # Both normal systems give it (the solver picks the smaller one).
    for small in (dls_normal(A, b, lam**2), dls_tall(A, b, lam**2)):
        np.testing.assert_allclose(small, ref, atol=tol)
    # It is the minimiser: small steps in any coordinate never lower the objective.
    f = P.objective(x)
    for i in range(len(x)):
        for step in (-1e-4, 1e-4):
            y = x.copy()
            y[i] += step
            assert P.objective(y) >= f - 1e-9 * (1.0 + abs(f))


@settings(max_examples=300, deadline=None, derandomize=True)
@given(problems())
def test_undamped_is_pinv(data):
    A, b, _ = data
    x = solve_unconstrained(as_problem(A, b))
    ref = np.linalg.pinv(A) @ b
    assert np.all(np.isfinite(x))
    np.testing.assert_allclose(x, ref, atol=1e-7 * (1 + np.abs(ref).max()))


def test_subnormal_jacobian_gives_finite_zero():
    P = qpik.Problem(2, 1)
    P.A[:, 0] = [2.2e-309, 0.0]
    P.b[:] = 1.0
    np.testing.assert_array_equal(solve_unconstrained(P), [0.0])
