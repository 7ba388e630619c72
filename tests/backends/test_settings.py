"""Backend settings are checked at construction, and qpsolvers' answers are labelled
honestly (accurate defaults, "inaccurate" when the solver stopped early)."""

import warnings

import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.backends import osqp_backend, qpsolvers_backend
from qpik.backends.base import ResultStatus
from qpik.backends.qpsolvers_backend import QpsolversBackend

from helpers import installed

# A bogus setting, and one real setting to show in the list, per backend name.
TYPOS = {
    "daqp": ("primal_tl", "primal_tol"),
    "osqp": ("eps_ab", "eps_abs"),
    "proxqp": ("eps", "eps_abs"),
    "quadprog": ("bogus", "factorized"),
    "clarabel": ("tol_fea", "tol_feas"),
    **{f"qpsolvers:{s}": t for s, t in {
        "daqp": ("primal_tl", "primal_tol"),
        "osqp": ("polish", "polishing"),  # osqp 0.x name: now a typo
        "proxqp": ("eps", "eps_abs"),
        "quadprog": ("bogus", "factorized"),
        "clarabel": ("tol_fea", "tol_feas"),
    }.items()},
}  # fmt: skip
VALID = {
    "daqp": {"primal_tol": 1e-7},
    "osqp": {"eps_abs": 1e-7},
    "proxqp": {"max_iter": 500},
    "quadprog": {"factorized": False},
    "clarabel": {"tol_feas": 1e-9},
    "qpsolvers:daqp": {"iter_limit": 100},
    "qpsolvers:osqp": {"eps_abs": 1e-8, "verbose": False},
    "qpsolvers:proxqp": {"max_iter": 500, "backend": "dense"},
    "qpsolvers:quadprog": {"factorized": False},
    "qpsolvers:clarabel": {"max_iter": 50},
}
BAD_VALUES = {
    "daqp": {"iter_limit": "many"},
    "osqp": {"eps_abs": "small"},
    "proxqp": {"eps_abs": "small"},
    "qpsolvers:daqp": {"iter_limit": "many"},
    "qpsolvers:osqp": {"solver_type": "magic"},
    "qpsolvers:clarabel": {"tol_feas": "small"},
}


@pytest.mark.parametrize("name", installed(TYPOS))
def test_setting_typo_lists_the_valid_keys(name):
    bogus, real = TYPOS[name]
    with pytest.raises(qpik.UnknownNameError, match=rf"{bogus!r}; valid choices: .*'{real}'"):
        backends.make(name, **{bogus: 1})


@pytest.mark.parametrize("name", installed(VALID))
def test_real_settings_are_accepted(name):
    backend = backends.make(name, **VALID[name])
    for key, value in VALID[name].items():
        assert backend.settings[key] == value


@pytest.mark.parametrize("name", installed(BAD_VALUES))
def test_bad_setting_value_fails_at_construction(name):
    with pytest.raises(qpik.InvalidValueError, match=next(iter(BAD_VALUES[name]))):
        backends.make(name, **BAD_VALUES[name])


def test_osqp_setting_names_come_from_osqp():
    names = osqp_backend.setting_names()
    assert {"eps_abs", "eps_rel", "polishing", "max_iter", "scaling", "rho"} <= set(names)
    assert set(osqp_backend.DEFAULTS) <= set(names)


@pytest.mark.parametrize("solver", sorted(qpsolvers_backend.DEFAULTS))
def test_qpsolvers_defaults_are_valid_settings(solver):
    assert set(qpsolvers_backend.DEFAULTS[solver]) <= set(qpsolvers_backend.setting_names(solver))


def test_a_bogus_quadprog_setting_fails_before_the_solver_exists():
    pytest.importorskip("quadprog")
    ur5e = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", model=ur5e)
    with pytest.raises(qpik.UnknownNameError, match="factorized"):
        qpik.Solver(
            [task], [qpik.VelocityLimit(ur5e)], backend="quadprog", backend_settings={"x": 1}
        )


# -- through the Solver: every backend path, before the Solver exists --------------------

SOLVER_TYPOS = {
    "daqp": {"iters": 5},
    "osqp": {"eps": 1e-3},
    "proxqp": {"eps": 1},
    "qpsolvers:osqp": {"eps": 1},
    "qpsolvers:daqp": {"eps_absolute": 1e-9},
}


@pytest.mark.parametrize("name", installed(SOLVER_TYPOS))
def test_a_solver_refuses_a_setting_typo_listing_the_valid_keys(name):
    with pytest.raises(qpik.UnknownNameError, match="valid choices"):
        qpik.Solver([], backend=name, backend_settings=SOLVER_TYPOS[name])
    with pytest.raises(qpik.UnknownNameError, match="valid choices"):
        qpik.Solver([], backend=name, backend_settings={"eps_absolute": 1e-9})


def test_settings_that_cannot_solve_a_test_qp_are_refused():
    for name, settings in [
        ("osqp", {"max_iter": 1}),
        ("osqp", {"max_iter": True}),
        ("daqp", {"primal_tol": True}),
        ("proxqp", {"max_iter": 0}),
    ]:
        with pytest.raises(qpik.InvalidValueError, match=r"test QP|must be a number"):
            qpik.Solver([], backend=name, backend_settings=settings)
    with pytest.raises(qpik.InvalidValueError, match="osqp rejects settings"):
        qpik.Solver([], backend="osqp", backend_settings={"max_iter": -1})
    assert qpik.Solver([], backend="osqp", backend_settings={"eps_abs": 1e-7})


# -- qpsolvers' osqp: accurate by default, no warning, honest status --------------------


def _problems(count: int, seed: int = 0) -> list[qpik.Problem]:
    """QPs of qpik's own ticks whose speed limit binds (ur5e, random q and targets)."""
    model = qpik.scenes.load("ur5e")
    rng = np.random.default_rng(seed)
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", orientation_cost=0.5, gain=20.0, model=model)
    limits = [qpik.VelocityLimit(model, 1.0), qpik.ConfigurationLimit(model)]
    lo, hi = model.jnt_range.T
    out = []
    for _ in range(count):
        cfg.update(rng.uniform(0.9 * lo, 0.9 * hi))
        T = np.eye(4)
        T[:3, 3] = rng.uniform([-0.6, -0.6, 0.1], [0.6, 0.6, 0.9])
        task.set_target(T)
        out.append(qpik.build_problem(cfg, [task], 1e-3, limits, 0.002).copy())
    return out


def test_qpsolvers_osqp_matches_daqp_without_warnings():
    problems = _problems(60)
    exact, generic = backends.make("daqp"), backends.make("qpsolvers:osqp")
    worst = 0.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # PendingDeprecationWarning of raise_error included
        for p in problems:
            ref = exact.solve(p, np.zeros(p.nv))
            res = generic.solve(p, np.zeros(p.nv))
            assert res.status == ResultStatus.OPTIMAL and not res.exact
            worst = max(worst, np.abs(np.clip(res.x, p.lower, p.upper) - ref.x).max())
    # qpsolvers' own default (eps 1e-3) is ~0.6 rad/s off on these; the native osqp ~1e-8
    assert worst < 1e-6


def test_stopped_early_is_inaccurate_or_failed_never_optimal():
    """qpsolvers says when a solver stopped early; the chain's check decides whether the
    answer is usable ("inaccurate") or a failure."""
    from qpik.backends.base import APPROXIMATE_TOLERANCE
    from qpik.backends.chain import check

    problem = _problems(1, seed=3)[0]
    ref = backends.make("daqp").solve(problem, np.zeros(problem.nv)).x
    tight = {"eps_abs": 1e-16, "eps_rel": 1e-16, "check_termination": 1}
    # Built directly: make() refuses settings that fail its test QP (max_iter=1 does).
    with pytest.raises(qpik.InvalidValueError, match="test QP"):
        backends.make("qpsolvers:osqp", max_iter=1, **tight)
    with pytest.warns(UserWarning, match="OSQP exited"):  # qpsolvers' own words
        close = QpsolversBackend("osqp", max_iter=200, **tight).solve(problem, ref * 0)
        far = QpsolversBackend("osqp", max_iter=1, **tight).solve(problem, ref * 0)
    assert close.status == ResultStatus.INACCURATE and "stopped early" in close.message
    assert check(close, problem, APPROXIMATE_TOLERANCE)[1] == ""
    np.testing.assert_allclose(close.x, ref, atol=1e-6)
    # Far from done: outside the box (a failure already) or failing the KKT check.
    assert "stopped early" in far.message
    residual, why = check(far, problem, APPROXIMATE_TOLERANCE)
    assert residual > APPROXIMATE_TOLERANCE and why
