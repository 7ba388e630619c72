"""Bad input, swept: every case raises a QpikError subclass before any state changes.

Numbers must be real numbers (no bools, strings, None, complex), arrays numeric (no
strings, bools or objects, no bools hidden in lists), finite where a value is expected,
and of the right shape."""

import mink
import numpy as np
import pytest

import qpik

from helpers import pose_matrix

BAD_NUMBERS = [np.nan, np.inf, -np.inf, "0.002", True, False, None, [0.002], 1j, object()]
NEGATIVE = [-1.0, -1e-12]


def bad_vectors(n):
    """Vectors of ``n`` numbers gone wrong in every way the sweep knows."""
    return [
        np.full(n, np.nan),
        np.r_[np.zeros(n - 1), np.inf],
        np.zeros(n + 1),
        np.zeros((n, 1)),
        np.zeros(n).astype(str),
        np.zeros(n, dtype=bool),
        np.zeros(n, dtype=object),
        [0.0] * (n - 1) + [True],
        ["0"] * n,
        "zeros",
        None,
        np.zeros(n) + 1j,
    ]


class World:
    """A UR5e with a pose task, a posture task, every limit, a solver and a controller,
    one tick in — and a snapshot of everything a failed call must not touch."""

    def __init__(self):
        model = self.model = qpik.scenes.load("ur5e")
        self.cfg = qpik.Configuration.from_keyframe(model, "home")
        self.tool = qpik.FrameTask("attachment_site", gain=2.0, model=model, name="tool")
        self.tool.set_target(
            pose_matrix(self.cfg.data.site_xpos[0] + [0.1, 0.0, 0.0]), np.full(6, 0.01)
        )
        self.posture = qpik.PostureTask(model, 0.1, name="posture")
        self.posture.set_target_from_configuration(self.cfg)
        limits = [
            qpik.VelocityLimit(model),
            qpik.ConfigurationLimit(model),
            qpik.AccelerationLimit(model, 10.0),
        ]
        self.solver = qpik.Solver([self.tool, self.posture], limits, damping=0.01)
        self.ctrl = qpik.Controller(self.solver, self.cfg, 0.002)
        self.ctrl.step()

    def snapshot(self):
        P = self.solver.problem
        return {
            "q": self.cfg.q.copy(),
            "tool target": self.tool.target.as_matrix().copy(),
            "tool velocity": self.tool.target_velocity,
            "tool gain": self.tool.gain,
            "tool costs": (self.tool.position_cost.copy(), self.tool.orientation_cost.copy()),
            "posture target": self.posture.target,
            "previous command": self.solver.previous_command.copy(),
            "problem": (P.A.copy(), P.b.copy(), P.lower.copy(), P.upper.copy()),
            "ticks": self.ctrl.ticks,
        }


def name(v) -> str:
    """``v`` in a test id: its repr, stable across runs (no object address)."""
    return "object()" if type(v) is object else repr(v)


def calls():
    """``(label, function of a World)`` for every bad-input case."""
    out = []

    def add(label, fn):
        out.append(pytest.param(fn, id=label))

    for v in BAD_NUMBERS + NEGATIVE + [0.0]:
        add(f"solve dt={name(v)}", lambda w, v=v: w.solver.solve(w.cfg, v))
        add(f"integrate dt={name(v)}", lambda w, v=v: w.cfg.integrate_inplace(np.zeros(6), v))
    for v in [*BAD_NUMBERS, *NEGATIVE, 0.0, 1.5, 1e308]:  # a control period of at most 1 s
        add(f"controller dt={name(v)}", lambda w, v=v: qpik.Controller(w.solver, w.cfg, v))
    for v in BAD_NUMBERS + NEGATIVE:
        add(f"gain={name(v)}", lambda w, v=v: setattr(w.tool, "gain", v))
        add(f"posture gain={name(v)}", lambda w, v=v: setattr(w.posture, "gain", v))
        add(f"damping={name(v)}", lambda w, v=v: qpik.Solver([w.tool], damping=v))
        add(f"lambda_max={name(v)}", lambda w, v=v: qpik.ManipulabilityDamping(v, 0.01))
        add(f"w0={name(v)}", lambda w, v=v: qpik.ManipulabilityDamping(0.05, v))
        add(f"epsilon={name(v)}", lambda w, v=v: qpik.SingularValueDamping(0.05, v))
        if v is not np.inf and v is not None:  # inf: no limit; None: the model's
            add(f"velocity limit={name(v)}", lambda w, v=v: qpik.VelocityLimit(w.model, v))
            add(f"acceleration limit={name(v)}", lambda w, v=v: qpik.AccelerationLimit(w.model, v))
        add(f"range gain={name(v)}", lambda w, v=v: qpik.ConfigurationLimit(w.model, gain=v))
        add(f"range margin={name(v)}", lambda w, v=v: qpik.ConfigurationLimit(w.model, margin=v))
        add(f"position cost={name(v)}", lambda w, v=v: w.tool.set_position_cost(v))
        add(f"orientation cost={name(v)}", lambda w, v=v: w.tool.set_orientation_cost(v))
        add(f"ticks={name(v)}", lambda w, v=v: w.ctrl.run(v))
    for i, v in enumerate(bad_vectors(6)):
        add(f"integrate velocity #{i}", lambda w, v=v: w.cfg.integrate_inplace(v, 0.002))
        if v is None:  # None means "as it is" / "resting" / "zeros" / "the model's" below
            continue
        add(f"update q #{i}", lambda w, v=v: w.cfg.update(v))
        add(f"posture target #{i}", lambda w, v=v: w.posture.set_target(v))
        add(f"feedforward #{i}", lambda w, v=v: w.tool.set_target(np.eye(4), v))
        add(f"velocity limits #{i}", lambda w, v=v: qpik.VelocityLimit(w.model, v))
        add(f"previous command #{i}", lambda w, v=v: setattr(w.solver, "previous_command", v))
        add(
            f"build_problem previous #{i}",
            lambda w, v=v: qpik.build_problem(
                w.cfg, w.solver.tasks, 0.01, w.solver.limits, 0.002, v, None, w.solver.problem
            ),
        )
    for i, T in enumerate([*bad_vectors(16)[:3], np.eye(4).astype(str), np.eye(4) * 2]):
        add(f"target pose #{i}", lambda w, T=T: w.tool.set_target(np.reshape(T, (-1,))[:16]))
    for label, T in [
        ("nan pose", pose_matrix([np.nan, 0, 0])),
        ("reflection", pose_matrix([0, 0, 0], -np.eye(3))),
        ("bottom row", np.eye(4) + np.eye(4)[::-1] * 0.1),
        ("string pose", np.eye(4).astype(str)),
        ("bool pose", np.eye(4, dtype=bool)),
        ("3x3 pose", np.eye(3)),
        ("list with a bool", [[True, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
    ]:
        add(label, lambda w, T=T: w.tool.set_target(T))
    for label, kwargs in [
        ("unknown backend", {"backend": "gurobi"}),
        ("unknown limit mode", {"limit_mode": "saturate"}),
        ("unknown fallback", {"fallback": "hold"}),
        ("closed form with qp limits", {"backend": "closed_form"}),
        ("always_qp not a bool", {"always_qp": "no"}),
    ]:
        add(label, lambda w, kw=kwargs: qpik.Solver([w.tool], w.solver.limits, **kw))
    for label, fn in [
        ("not a task", lambda w: qpik.Solver([mink.FrameTask("tcp", "site", 1.0, 1.0)])),
        ("not a limit", lambda w: qpik.Solver([w.tool], [object()])),
        ("same task twice", lambda w: qpik.Solver([w.tool, w.tool])),
        (
            "same limit twice",
            lambda w: qpik.Solver([w.tool], [*w.solver.limits, w.solver.limits[0]]),
        ),
        ("frame type", lambda w: qpik.FrameTask("tcp", "joint")),
        ("unknown frame", lambda w: qpik.FrameTask("tcp", model=w.model)),
        ("unknown keyframe", lambda w: w.cfg.update_from_keyframe("rest")),
        ("unknown joint", lambda w: qpik.VelocityLimit(w.model, {"elbow": 1.0})),
        ("joint value", lambda w: qpik.VelocityLimit(w.model, {"elbow_joint": "1"})),
        (
            "other model",
            lambda w: qpik.Solver(
                [w.tool], [qpik.VelocityLimit(qpik.scenes.load("panda"))], model=w.model
            ),
        ),
        ("unknown scene", lambda w: qpik.scenes.load("ur10")),
        (
            "can_be_singular not a bool",
            lambda w: qpik.MinkTask(
                mink.FrameTask("attachment_site", "site", 1.0, 1.0), can_be_singular="no"
            ),
        ),
    ]:
        add(label, fn)
    out += [pytest.param(fn, id=label) for label, fn in batch_calls()]
    return out


def batch_calls():
    """``(label, function of a World)``: bad input to the batch entry points (batch IK,
    lockstep solving, solve_ik_all), each refused before any work."""
    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, 3] = [0.4, 0.2, 0.4]
    Q = np.zeros((3, 6))

    def lockstep(w):
        return qpik.batch.BatchSolver(w.model, [w.tool], [qpik.VelocityLimit(w.model)])

    site = "attachment_site"
    out = [
        ("batch model name", lambda w: qpik.solve_ik_batch("ur5e", site, T)),
        ("batch targets str", lambda w: qpik.solve_ik_batch(w.model, site, T.astype(str))),
        ("batch targets bool", lambda w: qpik.solve_ik_batch(w.model, site, T.astype(bool))),
        ("batch targets object", lambda w: qpik.solve_ik_batch(w.model, site, T.astype(object))),
        (
            "batch positions with a bool",
            lambda w: qpik.solve_ik_batch(w.model, site, [[True, 0, 0]]),
        ),
        ("batch q0 str", lambda w: qpik.solve_ik_batch(w.model, site, T, q0=["0"] * 6)),
        ("batch q0 bool", lambda w: qpik.solve_ik_batch(w.model, site, T, q0=np.zeros(6, bool))),
        ("batch q0 nan", lambda w: qpik.solve_ik_batch(w.model, site, T, q0=np.full(6, np.nan))),
        ("lockstep model name", lambda w: qpik.batch.BatchSolver("ur5e", [w.tool])),
        ("lockstep q str", lambda w: lockstep(w).solve(Q.astype(str), 0.002)),
        ("lockstep q bool", lambda w: lockstep(w).solve(Q.astype(bool), 0.002)),
        ("lockstep q object", lambda w: lockstep(w).solve(Q.astype(object), 0.002)),
        ("lockstep q nan", lambda w: lockstep(w).solve(Q + np.nan, 0.002)),
        ("lockstep targets bool", lambda w: lockstep(w).solve(Q, 0.002, T.astype(bool))),
        ("lockstep targets str", lambda w: lockstep(w).solve(Q, 0.002, T.astype(str))),
        ("all model name", lambda w: qpik.solve_ik_all("ur5e", site, T[0])),
        ("all restarts", lambda w: qpik.solve_ik_all(w.model, site, T[0], restarts=3)),
        ("all q0", lambda w: qpik.solve_ik_all(w.model, site, T[0], q0=np.zeros(6))),
        ("all unknown option", lambda w: qpik.solve_ik_all(w.model, site, T[0], tol=1e-3)),
        ("all bad attempts", lambda w: qpik.solve_ik_all(w.model, site, T[0], attempts="8")),
    ]
    return out


CALLS = calls()


def test_the_sweep_is_large():
    assert len(CALLS) >= 191


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
@pytest.mark.parametrize("call", CALLS)
def test_bad_input_raises_early_and_changes_nothing(call):
    world = World()
    before = world.snapshot()
    with pytest.raises(qpik.QpikError):
        call(world)
    after = world.snapshot()
    for key, value in before.items():
        np.testing.assert_equal(after[key], value, err_msg=key)
    world.ctrl.step()  # and the world still works


def test_lists_of_arrays_are_numbers():
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", model=model)
    task.set_target([np.array(row) for row in np.eye(4)])  # rows as arrays: numbers
    np.testing.assert_array_equal(task.target.as_matrix(), np.eye(4))


class NanBox(qpik.BoxLimit):
    """A user limit with a NaN bound."""

    kind = qpik.BoxKind.POSITION

    def compute_box(self, configuration, dt, qdot_prev):
        lower = np.full(configuration.model.nv, -1.0)
        lower[2] = np.nan
        return qpik.Box(lower, np.ones(configuration.model.nv), self.kind)


@pytest.mark.parametrize("mode", ["qp", "clip", "scale"])
def test_a_nan_box_is_refused_before_it_reaches_a_command(mode):
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site")
    task.set_target(pose_matrix(cfg.data.site_xpos[0] + [0.2, 0, 0]))
    solver = qpik.Solver([task], [qpik.VelocityLimit(model), NanBox()], limit_mode=mode)
    with pytest.raises(qpik.InvalidValueError, match="NanBox returned a box with NaN"):
        solver.solve(cfg, 0.002)
    assert solver.previous_command is None


def test_a_non_finite_member_is_named():
    """In N members, the one with a NaN is named by its index, with its values."""
    model = qpik.scenes.load("ur5e")
    task = qpik.FrameTask("attachment_site", model=model)
    task.set_target(pose_matrix([0.4, 0.2, 0.4]))
    Q = np.zeros((4, 6))
    Q[2, 1] = np.nan
    solver = qpik.batch.BatchSolver(model, [task])
    with pytest.raises(qpik.InvalidValueError, match=r"configurations\[2\] must be finite"):
        solver.solve(Q, 0.002)
    targets = np.zeros((4, 3))
    targets[3, 0] = np.inf
    with pytest.raises(qpik.InvalidValueError, match=r"targets\[3\] must be finite"):
        qpik.solve_ik_batch(model, "attachment_site", targets)
    with pytest.raises(qpik.InvalidValueError, match=r"q0\[2\] must be finite"):
        qpik.solve_ik_batch(model, "attachment_site", np.zeros((4, 3)), q0=Q)
