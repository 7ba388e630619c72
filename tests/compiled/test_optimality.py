"""The compiled check of answers with rows against the reference (``qpik.optimality``):
the NNLS against SciPy's, the row violation and the KKT residual on QPs with box
bounds, inequality and equality rows, at their optima and away from them, and the
backend chain's verdicts with either check."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls as scipy_nnls

import qpik
from qpik import optimality
from qpik.backends.base import EXACT_TOLERANCE
from qpik.backends.chain import check
from qpik.backends.daqp_backend import DaqpBackend
from qpik.problem import Problem

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def fast():
    from qpik.compiled import optimality as compiled_optimality

    return compiled_optimality


def nnls_of(M, d):
    from qpik.compiled.nnls import nnls

    return nnls(M, d)


def problems(seed: int, count: int):
    """QPs of 7 joints: a random task, speed limits that bind, 4 inequality rows of
    which one is inactive and one all zeros, and 0 or 1 equality rows."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        nv, p = 7, i % 2
        P = Problem(6, nv, 4, p)
        P.A[:] = rng.normal(size=(6, nv))
        P.b[:] = rng.normal(size=6) * rng.choice([1.0, 20.0])
        P.diag[:] = 1e-3
        P.lower[:], P.upper[:] = -1.0, 1.0
        P.G[:2] = rng.normal(size=(2, nv))
        P.h[:2] = rng.normal(size=2) * 0.3 + 0.2
        P.G[2] = rng.normal(size=nv)  # inactive: h = inf
        P.E[:] = rng.normal(size=(p, nv))
        P.f[:] = rng.normal(size=p) * 0.1
        out.append(P)
    return out


def test_nnls_is_scipys():
    rng = np.random.default_rng(0)
    for _ in range(300):
        m, n = rng.integers(2, 9), rng.integers(1, 9)
        M, d = rng.normal(size=(m, n)), rng.normal(size=m) * 3.0
        ours, converged = nnls_of(M, d)
        theirs, _ = scipy_nnls(M, d)
        assert converged and (ours >= 0.0).all()
        residual = np.linalg.norm(M @ ours - d)
        assert residual <= np.linalg.norm(M @ theirs - d) * (1 + 1e-10) + 1e-12
        if n <= m:  # a unique minimiser: the same point
            np.testing.assert_allclose(ours, theirs, rtol=1e-8, atol=1e-10)


def test_the_compiled_residuals_are_the_references():
    backend = DaqpBackend()
    rng = np.random.default_rng(1)
    optimal = perturbed = 0
    for P in problems(2, 200):
        result = backend.solve(P, np.zeros(P.nv))
        if result.x is None:
            continue
        for x in (result.x, result.x + rng.normal(size=P.nv) * 1e-3):
            x = np.clip(x, P.lower, P.upper)
            ref_rows = optimality.row_violation(P, x)
            ours_rows = fast().row_violation(P.G, P.h, P.E, P.f, x)
            assert ours_rows == pytest.approx(ref_rows, rel=1e-12, abs=1e-15)
            ref = optimality.kkt_residual(P, x)
            ours = fast().kkt_residual_rows(P.A, P.b, P.diag, P.lower, P.upper, P.G, P.h, P.E, x)
            assert ours == pytest.approx(ref, rel=1e-6, abs=1e-13)
            if ref <= EXACT_TOLERANCE:
                optimal += 1
            else:
                perturbed += 1
    assert optimal > 150 and perturbed > 150


def test_the_compiled_row_violation_names_what_the_reference_does():
    P = Problem(1, 2, 2, 1)
    x = np.array([1.0, 2.0])
    P.G[0], P.h[0] = (0.0, 0.0), -1.0  # a zero row that cannot be met
    assert fast().row_violation(P.G, P.h, P.E, P.f, x) == optimality.row_violation(P, x) == np.inf
    P.h[0] = np.inf
    P.E[0], P.f[0] = (3.0, 4.0), 1.0  # |3 + 8 − 1| / 5
    assert fast().row_violation(P.G, P.h, P.E, P.f, x) == pytest.approx(2.0)
    assert optimality.row_violation(P, x) == pytest.approx(2.0)
    x[0] = np.nan
    assert fast().row_violation(P.G, P.h, P.E, P.f, x) == optimality.row_violation(P, x) == np.inf
    x[0] = 1.0
    for M in (P.G, P.E):  # a NaN in a row
        M[0, 0] = np.nan
        assert fast().row_violation(P.G, P.h, P.E, P.f, x) == np.inf
        assert optimality.row_violation(P, x) == np.inf
        M[0, 0] = 0.0 if M is P.G else 3.0


def test_the_chain_gives_the_same_verdicts_with_either_check():
    backend = DaqpBackend()
    rng = np.random.default_rng(3)
    verdicts = set()
    for P in problems(4, 100):
        result = backend.solve(P, np.zeros(P.nv))
        if result.x is None:
            continue
        for noise in (0.0, 1e-7, 1e-3):
            x = result.x + rng.normal(size=P.nv) * noise
            a = check(result._replace(x=x.copy()), P, 1e-6)
            b = check(result._replace(x=x.copy()), P, 1e-6, fast().problem_check)
            assert (a[1] == "") == (b[1] == ""), (a, b)
            assert a[0] == pytest.approx(b[0], rel=1e-6, abs=1e-13)
            verdicts.add(a[1] == "")
    assert verdicts == {True, False}


def test_the_nnls_scales_with_its_right_hand_side():
    """The answer for ``s d`` is ``s`` times the answer for ``d``, down to gradients far
    below any tolerance (a converged tick's)."""
    rng = np.random.default_rng(5)
    for _ in range(100):
        M = rng.normal(size=(5, 4))
        M /= np.linalg.norm(M, axis=0)
        d = rng.normal(size=5)
        mu, converged = nnls_of(M, d)
        assert converged
        for s in (1e-16, 1e-12, 1e6):
            scaled, ok = nnls_of(M, s * d)
            assert ok
            np.testing.assert_allclose(scaled, s * mu, rtol=1e-9, atol=1e-9 * s * mu.max())


def test_the_nnls_of_dependent_columns_is_scipys_minimum():
    """An equality row enters the check with both signs (``u`` and ``−u``), and rows can
    be parallel: the minimum is SciPy's, without the huge coefficients a rounding-level
    pivot gives."""
    rng = np.random.default_rng(6)
    for _ in range(3000):
        m = int(rng.integers(2, 5))
        u = rng.normal(size=m)
        u /= np.linalg.norm(u)
        others = rng.normal(size=(m, int(rng.integers(0, 3))))
        M = np.column_stack([u, -u, *others.T, u])
        d = rng.normal(size=m) * 10.0 ** rng.integers(-8, 4)
        ours, converged = nnls_of(M, d)
        theirs, _ = scipy_nnls(M, d)
        assert converged and (ours >= 0).all() and np.abs(ours).max() < 1e3 * np.abs(d).max()
        r_ours, r_theirs = np.linalg.norm(M @ ours - d), np.linalg.norm(M @ theirs - d)
        assert r_ours <= r_theirs + 1e-10 * np.linalg.norm(d)


def test_residuals_of_equality_rows_and_tiny_gradients_are_the_references():
    """Near-optimal answers of QPs with an equality row (both signs in the check), and a
    converged tick whose gradient is 1e-15: the same residuals, the same verdicts."""
    rng = np.random.default_rng(0)
    for _ in range(500):
        P = Problem(4, 3, 1, 1)
        P.A[:], P.b[:] = rng.normal(size=(4, 3)), rng.normal(size=4) * 100.0
        P.diag[:], P.lower[:], P.upper[:] = 1e-3, -1e3, 1e3
        P.G[0], P.h[0] = rng.normal(size=3), np.inf
        P.E[0], P.f[0] = rng.normal(size=3), rng.normal()
        result = DaqpBackend().solve(P, np.zeros(3))
        if result.x is None:
            continue
        x = result.x + rng.normal(size=3) * 1e-8 * np.abs(result.x).max()
        ref = optimality.kkt_residual(P, x.copy())
        ours = fast().kkt_residual_rows(P.A, P.b, P.diag, P.lower, P.upper, P.G, P.h, P.E, x)
        assert ours == pytest.approx(ref, rel=1e-3, abs=1e-14)
    P = Problem(2, 2, 1, 0)  # joint 0 held at its upper bound 0, one live row far off
    P.A[:], P.b[:], P.diag[:] = np.eye(2), (1e-15, 0.0), 1e-4
    P.lower[:], P.upper[:] = -1.0, (0.0, 1.0)
    P.G[0], P.h[0] = (0.0, 1.0), 1.0
    x = np.zeros(2)
    assert optimality.kkt_residual(P, x) == 0.0
    assert fast().kkt_residual_rows(P.A, P.b, P.diag, P.lower, P.upper, P.G, P.h, P.E, x) == 0.0


@pytest.mark.parametrize("side", ["lower", "upper"])
def test_a_nan_bound_fails_either_check(side):
    P = problems(7, 1)[0]
    x = np.zeros(P.nv)
    getattr(P, side)[2] = np.nan
    result = DaqpBackend().solve(problems(7, 1)[0], x)
    for checks in (None, fast().problem_check):
        residual, why = check(result._replace(x=x.copy()), P, 1e-6, checks)
        assert residual == np.inf and "outside the box" in why
