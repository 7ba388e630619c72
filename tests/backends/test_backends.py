"""Backends (``qpik.backends``): the result every backend returns, the closed form as
a backend, optimality of the box QP, and names that list the valid choices."""

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import qpik
from qpik import backends
from qpik.backends import BackendResult, ClosedFormBackend, ResultStatus
from qpik.backends.closed_form import dls_normal, dls_tall, solve_unconstrained

from helpers import (
    SCENES,
    SITE,
    installed,
    kkt_residual,
    pose_matrix,
    position_task_at_random,
    random_q,
)

KNOWN = [
    "closed_form",
    "daqp",
    "osqp",
    "proxqp",
    "quadprog",
    "clarabel",
    *(f"qpsolvers:{s}" for s in ("daqp", "osqp", "proxqp", "quadprog", "clarabel")),
]
OPTIONAL = ("quadprog", "clarabel")


ALL = installed(list(dict.fromkeys([*KNOWN, *backends.available()])))
QP = [p for p in ALL if p.values[0] != "closed_form"]


def binding_problems(name, rng, count=6):
    """Problems of random ticks where the velocity box binds (the closed form leaves it)."""
    model = qpik.scenes.load(name)
    limits = [qpik.VelocityLimit(model, 0.5), qpik.ConfigurationLimit(model)]
    out = []
    while len(out) < count:
        cfg = qpik.Configuration(model, random_q(model, rng))
        task = qpik.FrameTask(
            SITE[name], orientation_cost=0.0 if name == "two_link" else 0.5, gain=10.0
        )
        p = cfg.get_transform_frame_to_world(SITE[name], "site").translation()
        target = p + rng.normal(scale=0.3, size=3)
        if name == "two_link":
            target[2] = 0.0
        task.set_target(pose_matrix(target))
        P = qpik.build_problem(cfg, [task], 1e-2, limits, 0.01)
        if not qpik.limits.handling.inside(solve_unconstrained(P), P.lower, P.upper):
            out.append(P.copy())
    return out


@pytest.fixture(scope="module")
def problems():
    rng = np.random.default_rng(40)
    return {name: binding_problems(name, rng) for name in SCENES}


# -- every backend's result ------------------------------------------------------------


@pytest.mark.parametrize("backend", ALL)
def test_every_backend_returns_a_backend_result(backend, problems):
    b = backends.make(backend)
    assert b.name in (backend, f"qpsolvers:{backend}")
    for P in problems["panda"]:
        res = b.solve(P, np.zeros(P.nv))
        assert isinstance(res, BackendResult) and isinstance(res.status, ResultStatus)
        assert res.status is not ResultStatus.FAILED and res.exact is b.exact
        assert res.x.shape == (P.nv,) and np.all(np.isfinite(res.x))
        assert b.handles_bounds == (backend != "closed_form")


@pytest.mark.filterwarnings("ignore:Clarabel.rs terminated:UserWarning")
@pytest.mark.parametrize("backend", QP)
def test_a_backend_failure_is_a_result_not_an_exception(backend, problems):
    P = problems["ur5e"][0].copy()
    P.lower[0], P.upper[0] = 1.0, -1.0  # an empty box: no solution
    res = backends.make(backend).solve(P, np.zeros(P.nv))
    assert isinstance(res, BackendResult)
    assert res.status is ResultStatus.FAILED and res.x is None and res.message


def test_closed_form_backend_ignores_the_box(problems):
    b = ClosedFormBackend()
    assert backends.make("closed_form").__class__ is ClosedFormBackend
    assert not b.handles_bounds and b.exact
    for name in SCENES:
        for P in problems[name]:
            res = b.solve(P, np.full(P.nv, 0.3))
            assert res.status is ResultStatus.OPTIMAL and res.exact
            np.testing.assert_array_equal(res.x, solve_unconstrained(P))
            assert not qpik.limits.handling.inside(res.x, P.lower, P.upper)


# -- names -----------------------------------------------------------------------------


def test_bad_names_and_settings_list_valid_choices():
    with pytest.raises(qpik.UnknownNameError, match="foo") as err:
        backends.make("closed_form", foo=1)
    assert err.value.valid == [] and "valid choices" in str(err.value)  # takes no settings
    with pytest.raises(qpik.UnknownBackendError, match="gurobi") as err:
        backends.make("gurobi")
    assert err.value.valid == sorted(backends.available())
    with pytest.raises(qpik.UnknownBackendError):
        backends.make(None)


def test_available_names_every_installed_solver():
    names = backends.available()
    assert names[0] == "closed_form" and {"daqp", "osqp", "proxqp"} <= set(names)
    for s in qpsolvers.available_solvers:
        assert f"qpsolvers:{s}" in names and s in names
    assert len(names) == len(set(names))


def test_missing_optional_solvers_are_skipped_not_failed(monkeypatch):
    """Simulated absence: without quadprog and clarabel in qpsolvers, their names leave
    ``available()``, ``make`` says what is available, and this file's parameters skip."""
    kept = [s for s in qpsolvers.available_solvers if s not in OPTIONAL]
    monkeypatch.setattr(qpsolvers, "available_solvers", kept)
    names = backends.available()
    for s in OPTIONAL:
        assert s not in names and f"qpsolvers:{s}" not in names
        with pytest.raises(qpik.UnknownBackendError) as err:
            backends.make(s)
        assert err.value.valid == sorted(names)
    params = installed(KNOWN)
    skipped = {p.values[0] for p in params if p.marks}
    assert skipped == {n for n in KNOWN if n.split(":")[-1] in OPTIONAL}
    assert all(m.name == "skip" for p in params for m in p.marks)


# -- optimality of the box QP ----------------------------------------------------------

EXACT_QP = installed(["daqp", "quadprog", "qpsolvers:daqp", "qpsolvers:quadprog"])
APPROX_QP = installed(["osqp", "proxqp", "clarabel", "qpsolvers:osqp", "qpsolvers:proxqp"])


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("backend", EXACT_QP)
def test_exact_backends_agree_and_meet_kkt_where_the_box_binds(backend, name, problems):
    b, ref = backends.make(backend), backends.make("daqp")
    assert b.exact
    for P in problems[name]:
        x = b.solve(P, np.zeros(P.nv)).x
        x_ref = ref.solve(P, np.zeros(P.nv)).x
        np.testing.assert_allclose(x, x_ref, atol=1e-9, rtol=0)
        scale = 1.0 + np.abs(P.gradient()).max()
        assert kkt_residual(P, x) <= 1e-9 * scale
        on_bound = (np.abs(x - P.lower) <= 1e-12) | (np.abs(x - P.upper) <= 1e-12)
        assert on_bound.any()  # the box binds: the KKT check is not the unconstrained one


@pytest.mark.parametrize("name", SCENES)
@pytest.mark.parametrize("backend", APPROX_QP)
def test_approximate_backends_from_a_cold_start_meet_the_exact_answer(backend, name, problems):
    """To their tolerance: projected onto the box (as the Solver does), the objective is
    the optimum's to 1e-5 relative and the answer within 1e-4 rad/s (a residual of 1e-9
    can move x by residual / smallest eigenvalue of H, and λ² = 1e-4 here)."""
    b, ref = backends.make(backend), backends.make("daqp")
    assert not b.exact
    for P in problems[name]:
        b.reset()
        res = b.solve(P, np.zeros(P.nv))
        assert res.status is ResultStatus.OPTIMAL
        x = np.clip(res.x, P.lower, P.upper)
        x_ref = ref.solve(P, np.zeros(P.nv)).x
        f_ref = P.objective(x_ref)
        gap = P.objective(x) - f_ref
        assert -1e-12 * (1.0 + f_ref) <= gap <= 1e-5 * (1.0 + f_ref)
        np.testing.assert_allclose(x, x_ref, atol=1e-4, rtol=0)


def test_kkt_residual_detects_a_wrong_answer(problems):
    P = problems["panda"][0]
    x = backends.make("daqp").solve(P, np.zeros(P.nv)).x
    assert kkt_residual(P, x) < 1e-9
    assert kkt_residual(P, np.clip(solve_unconstrained(P), P.lower, P.upper)) > 1e-3
    assert kkt_residual(P, x + 1e-3 * (P.upper - P.lower) / 2) > 1e-6


# -- every backend against the closed form where no bound binds ------------------------


@pytest.mark.parametrize("backend", EXACT_QP + APPROX_QP)
@pytest.mark.parametrize("name", SCENES)
def test_backends_match_closed_form_without_active_limit(backend, name, models):
    rng = np.random.default_rng(13)
    # Approximate solvers agree to their tolerance; qpsolvers' generic path is given
    # tight settings (its defaults are looser).
    tol = 1e-8 if backends.make(backend).exact else 1e-5
    settings = {
        "qpsolvers:osqp": {"eps_abs": 1e-9, "eps_rel": 1e-9},
        "qpsolvers:proxqp": {"eps_abs": 1e-10},
    }.get(backend, {})
    model = models[name]
    for _ in range(8):
        cfg, task = position_task_at_random(name, models, rng)
        limits = [qpik.VelocityLimit(model, 1e3), qpik.ConfigurationLimit(model, margin=0.0)]
        ref = qpik.Solver([task], damping=0.05, backend="closed_form", limit_mode="clip").solve(
            cfg, 0.01
        )
        sol = qpik.Solver(
            [task], limits, damping=0.05, backend=backend, backend_settings=settings, always_qp=True
        ).solve(cfg, 0.01)
        assert sol.backend == backend and not sol.active_bounds.any()
        np.testing.assert_allclose(sol.qdot, ref.qdot, atol=tol, rtol=0)


# -- the closed form: its DLS paths against the SVD (hypothesis) -----------------------

# Entries 0 or 1e-6 ≤ |a| ≤ 10: Jacobian-like magnitudes (below ~1e-154 qpik deliberately
# treats a singular value as zero, unlike numpy's purely relative cutoff).
finite = st.one_of(st.just(0.0), st.floats(1e-6, 10.0), st.floats(-10.0, -1e-6))


@st.composite
def random_problems(draw):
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
@given(random_problems())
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
@given(random_problems())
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
