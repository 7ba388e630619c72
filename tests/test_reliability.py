"""Reliability: no answer trusted (fault injection), failures rescued, repeatable runs.
(The sweep of bad input is tests/test_inputs.py; backend settings tests/backends/.)"""

import subprocess
import sys

import numpy as np
import pytest

import qpik
from qpik import backends
from qpik.backends import Backend, BackendResult, ResultStatus

from helpers import needs, pose_matrix

# -- fault injection: answers that must not be used --------------------------------------


class Liar(Backend):
    """Returns ``answer(problem)`` and calls it optimal."""

    name = "liar"
    exact = True

    def __init__(self, answer):
        super().__init__()
        self.answer = answer

    def solve(self, problem, x0):
        return BackendResult(self.answer(problem), ResultStatus.OPTIMAL, True)


LIES = {
    "nan": lambda P: np.full(P.nv, np.nan),
    "inf": lambda P: np.r_[np.inf, np.zeros(P.nv - 1)],
    "far outside the box": lambda P: 10.0 * P.upper,
    "inside but not optimal": lambda P: 0.5 * (P.lower + P.upper),
    "wrong shape": lambda P: np.zeros(P.nv + 1),
}


@pytest.fixture
def liar(monkeypatch):
    """``qpik.Solver(backend="liar:<lie>")`` builds a lying backend (the rescue is real)."""
    real = backends.make

    def make(name, **settings):
        if name.startswith("liar:"):
            return Liar(LIES[name.split(":", 1)[1]])
        return real(name, **settings)

    monkeypatch.setattr(backends, "make", make)


def reaching_panda():
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("tcp", gain=10.0)
    task.set_target(pose_matrix(cfg.data.site_xpos[model.site("tcp").id] + [0.4, 0.2, 0.3]))
    limits = [
        qpik.VelocityLimit(model),
        qpik.ConfigurationLimit(model),
        qpik.AccelerationLimit(model, 20.0),
    ]
    return model, cfg, task, limits


@pytest.mark.parametrize("lie", list(LIES))
def test_a_lying_backend_is_caught_and_rescued(liar, lie):
    model, cfg, task, limits = reaching_panda()
    ctrl = qpik.Controller(qpik.Solver([task], limits, backend=f"liar:{lie}"), cfg, 0.002)
    reference = qpik.Controller(
        qpik.Solver([task], limits, backend="daqp"),
        qpik.Configuration.from_keyframe(model, "home"),
        0.002,
    )
    for _ in range(50):
        sol, ref = ctrl.step(), reference.step()
        assert np.isfinite(sol.qdot).all() and sol.status == "optimal"
        if sol.kkt_residual is not None:  # a QP tick: the lie was caught, daqp answered
            assert sol.backend == "daqp" and sol.reason.startswith("liar:")
            assert sol.kkt_residual <= 1e-9
        np.testing.assert_allclose(sol.qdot, ref.qdot, atol=1e-9)
        assert np.isfinite(ctrl.solver.previous_command).all()  # no NaN in the state
    assert np.all(np.abs(sol.qdot) <= qpik.scenes.velocity_limits(model) + 1e-12)


def test_when_the_rescue_fails_too_nothing_bad_enters_the_state(liar, monkeypatch):
    _model, cfg, task, limits = reaching_panda()
    nan = Liar(LIES["nan"])
    monkeypatch.setattr(
        qpik.backends.chain.BackendChain, "_rescuer", lambda self, proximal=False: nan
    )
    solver = qpik.Solver([task], limits, backend="liar:nan")
    with pytest.raises(qpik.SolverError, match="daqp: a non-finite"):
        solver.solve(cfg, 0.002)  # the acceleration box binds at once: a QP tick
    assert solver.previous_command is None  # nothing entered the state
    safe = qpik.Solver([task], limits, backend="liar:nan", fallback="clip")
    for _ in range(20):
        sol = safe.solve(cfg, 0.002)
        assert np.isfinite(sol.qdot).all() and sol.status in ("optimal", "fallback")
        assert np.all((sol.lower <= sol.qdot) & (sol.qdot <= sol.upper))
        cfg.integrate_inplace(sol.qdot, 0.002)
    assert np.isfinite(safe.previous_command).all()


# -- failures of real backends, rescued ----------------------------------------------------


@pytest.mark.parametrize("backend", ["quadprog", "qpsolvers:quadprog"])
def test_quadprog_on_problems_it_cannot_take(backend):
    if backend not in backends.available():
        pytest.skip("quadprog not installed")
    # A zero-width box: joint 4 outside its range meets its speed limit.
    model = qpik.scenes.load("panda")
    q = model.key_qpos[0].copy()
    q[3] = 0.1
    cfg = qpik.Configuration(model, q)
    task = qpik.FrameTask("tcp", orientation_cost=0.0, gain=5.0)
    task.set_target(pose_matrix(cfg.data.site_xpos[model.site("tcp").id] + [0, 0, 0.5]))
    limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
    sol = qpik.Solver([task], limits, damping=0.01, backend=backend).solve(cfg, 0.002)
    assert sol.status == "optimal" and sol.lower[3] == sol.upper[3] == sol.qdot[3]
    assert sol.backend == backend  # the fixed joint is eliminated for quadprog
    # Without damping at the singular q = 0 of the UR5e: H is singular, daqp rescues.
    ur5e = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration(ur5e, np.zeros(6))
    task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=5.0)
    task.set_target(pose_matrix(cfg.data.site_xpos[0] + [0.3, 0.2, -0.4]))
    solver = qpik.Solver([task], [qpik.VelocityLimit(ur5e, 0.5)], damping=0.0, backend=backend)
    sol = solver.solve(cfg, 0.002)
    assert sol.status == "optimal" and sol.backend == "daqp"
    assert "positive definite" in sol.reason and "damping > 0" in sol.reason


def test_tiny_damping_near_the_ranges_never_raises():
    """λ = 1e-6 (H nearly singular) with joints 1e-4 rad inside their ranges: daqp
    alone reports some of these box QPs infeasible; the chain's proximal and regularised
    retries solve every one, each answer checked against the original problem."""
    model = qpik.scenes.load("ur5e")
    lo, hi = model.jnt_range.T
    rng = np.random.default_rng(0)
    rescued = 0
    for _ in range(40):
        q = np.where(rng.random(6) < 0.5, lo + 1e-4, hi - 1e-4)
        q = np.where(rng.random(6) < 0.5, q, rng.uniform(lo, hi))
        cfg = qpik.Configuration(model, q)
        task = qpik.FrameTask("attachment_site", model=model, gain=rng.uniform(1, 50))
        task.set_target(pose_matrix(rng.uniform([-0.6, -0.6, 0.0], [0.6, 0.6, 0.8])))
        limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
        sol = qpik.Solver([task], limits, damping=1e-6).solve(cfg, 0.002)
        assert sol.status in ("optimal", "inaccurate"), sol.reason
        assert np.all((sol.lower <= sol.qdot) & (sol.qdot <= sol.upper))
        rescued += "daqp exitflag" in sol.reason
    assert rescued > 0  # the case arises in this draw: the retries were exercised


# -- repeatability --------------------------------------------------------------------------

RUN = """
import numpy as np, qpik
model = qpik.scenes.load("panda")
cfg = qpik.Configuration.from_keyframe(model, "home")
task = qpik.FrameTask("tcp", gain=10.0)
rng = np.random.default_rng(3)
limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model),
          qpik.AccelerationLimit(model, 20.0)]
ctrl = qpik.Controller(qpik.Solver([task], limits, damping=0.01, backend=BACKEND), cfg, 0.002)
out = []
for k in range(600):
    if k % 100 == 0:
        T = np.eye(4)
        T[:3, 3] = rng.uniform(-0.6, 0.6, 3) + [0.3, 0.0, 0.5]
        task.set_target(T)
    out.append(ctrl.step().qdot)
QDOT = np.array(out)
"""


def run_once(backend):
    namespace = {}
    exec(RUN.replace("BACKEND", repr(backend)), namespace)
    return namespace["QDOT"]


def run_in_subprocess(backend):
    code = RUN.replace("BACKEND", repr(backend)) + "\nprint(QDOT.tobytes().hex())\n"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return np.frombuffer(bytes.fromhex(out.stdout.strip()), dtype=float).reshape(600, 7)


@pytest.mark.parametrize("backend", ["daqp", "osqp", "quadprog", "clarabel"])
def test_repeatable_backends_give_bit_identical_runs(backend):
    for mark in needs(backend):
        pytest.skip(mark.kwargs["reason"])
    assert backends.make(backend).repeatable
    first = run_once(backend)
    np.testing.assert_array_equal(run_once(backend), first)  # in one process
    if backend in ("daqp", "osqp"):  # and across processes
        np.testing.assert_array_equal(run_in_subprocess(backend), first)


def test_proxqp_is_marked_not_repeatable_and_stays_close():
    assert not backends.make("proxqp").repeatable
    assert not backends.make("qpsolvers:proxqp").repeatable
    a, b = run_once("proxqp"), run_once("proxqp")
    assert np.abs(a - b).max() < 1e-8  # the documented spread, not bit-identical


# -- review findings, each a test ----------------------------------------------------------


def test_a_heavy_task_at_rest_passes_the_exact_check():
    """The residual is relative to |Hx|: rounding there is not a failure (cost 1e4)."""
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    rng = np.random.default_rng(4)
    for cost in (1e3, 1e4, 1e5):
        task = qpik.FrameTask("tcp", position_cost=cost, orientation_cost=cost)
        task.set_target_from_configuration(cfg)  # at rest: c ≈ 0
        limits = [qpik.VelocityLimit(model), qpik.AccelerationLimit(model, 20.0)]
        solver = qpik.Solver([task], limits)
        for _ in range(20):
            solver.previous_command = rng.uniform(-1.0, 1.0, 7)  # still moving
            sol = solver.solve(cfg, 0.002)
            assert sol.status == "optimal" and sol.backend in ("daqp", "box_qp", "closed_form")
