r"""A :class:`~qpik.Plant` that is a simulated arm: MuJoCo physics under the joint servo.

The control loop and the physics run at their own rates: each control period ``dt``
(the :class:`~qpik.Controller`'s, e.g. 2 ms = 500 Hz) is ``n = dt / h`` physics steps
of the model's ``opt.timestep`` ``h`` (e.g. 0.5 ms = 2 kHz; ``dt`` must be a whole
multiple of it). Within a period the reference is a zero-order hold of the commanded
velocity and its integral:

.. math::

    \dot q_d(t) = \dot q_k, \qquad q_d(t_k + i h) = q_{d,k} + i\,h\,\dot q_k,
    \qquad i = 0 \dots n - 1,

and before each physics step the servo writes
:math:`\tau = \operatorname{sat}(K_p (q_d - q) + K_d (\dot q_d - \dot q) + g(q))` into
``data.ctrl`` (:class:`~qpik.servo.JointServo`). After the period the controller's
configuration is the *measured* ``q`` (the solver closes its task loop on the simulated
arm), while :math:`q_d` keeps integrating its own commands.

- **velocity mode**: :meth:`apply`, the Plant seam — a differential-IK command
  :math:`\dot q_k` each tick (``Controller(solver, cfg, dt, plant=PhysicsPlant(...))``);
- **position mode**: :meth:`track` with :math:`\dot q_k = 0` — drive to a fixed
  :math:`q_d` (e.g. from :func:`qpik.solve_ik`).

Both are the one loop of :meth:`track`. What the plant refuses (its inputs) and
detects (MuJoCo's silent resets) is :mod:`qpik.servo.plant_checks`. The period stays
one module — its reference loop beside the compiled periods it dispatches to, and the
state they leave (the reference, the last torque) — because each path must leave the
plant as the other does.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple, cast

import mujoco
import numpy as np

from .. import compiled
from ..configuration import Configuration
from ..controller import Plant
from ..exceptions import InvalidValueError
from ..validation import check_dt, short_finite
from .actuated import ActuatorServo
from .compiled_period import BAD_REFERENCE, CompiledActuatedPeriod, CompiledPeriod
from .joint_servo import JointServo
from .plant_checks import (
    RESET_WARNINGS,
    check_configuration,
    check_data,
    check_step,
    checked_vector,
    divergence_error,
    finite_pair,
    name_bad_reference,
    plain_pair,
    reset_counts,
    reset_error,
    warning_counters,
)


class ServoTick(NamedTuple):
    """The state at the end of one control period, as plant listeners see it.

    Attributes:
        time: Simulated time at the end of the period (s).
        q, qdot: Measured joint positions (rad) and velocities (rad/s) (copies).
        q_d, qdot_d: The reference at the end of the period and the period's held
            velocity command (copies).
        tau: The torque of the period's last physics step (N·m, copy).
        saturated: Per joint, whether any physics step of the period clipped τ (with
            an :class:`~qpik.servo.ActuatorServo`, the period's last step).
        configuration: The controller's configuration, at the measured ``q`` (live).
    """

    time: float
    q: np.ndarray
    qdot: np.ndarray
    q_d: np.ndarray
    qdot_d: np.ndarray
    tau: np.ndarray
    saturated: np.ndarray
    configuration: Configuration


class PhysicsPlant(Plant):
    """MuJoCo physics of ``servo.model`` driven by ``servo`` (module docstring).

    Args:
        servo: The joint servo (:class:`~qpik.servo.JointServo`, the law in qpik, or
            :class:`~qpik.servo.ActuatorServo`, the law inside MuJoCo's actuators);
            its model is the one simulated.
        data: The simulation's data, its state the start (the reference at its
            ``qpos``). Default: a new ``MjData``, put at rest at the configuration of
            the first control period (or by :meth:`reset`).

    Raises:
        InvalidValueError: the physics step is too long for the servo's damping (at
            the home keyframe, :func:`~qpik.servo.largest_stable_step`).

    Attributes:
        data: The simulation state (``time``, ``qpos``, ``qvel``, ``ctrl``).
        q_d, qdot_d: The servo's reference (rad, rad/s).
        tau: The torque of the last physics step (N·m).
        listeners: Called with a :class:`~qpik.servo.ServoTick` after every control period.
    """

    def __init__(self, servo: JointServo | ActuatorServo, data: mujoco.MjData | None = None):
        if not isinstance(servo, (JointServo, ActuatorServo)):
            raise InvalidValueError(
                f"servo must be a qpik.servo.JointServo or ActuatorServo, got {servo!r}"
            )
        self.servo = servo
        self.model = servo.model
        self._opt = servo.model.opt  # a view of the model's options: one lookup
        self._nv = servo.model.nv
        check_step(self.model, servo)
        self.data = mujoco.MjData(self.model) if data is None else check_data(self.model, data)
        self._counters = (self.data, warning_counters(self.data))
        self._fits: object = None  # the last configuration's data checked against the model
        self.q_d = self.data.qpos.copy()
        self.qdot_d = np.zeros(self.model.nv)
        self.tau = np.zeros(self.model.nv)
        self._tau_rows: np.ndarray | None  # (set by tau's setter) a compiled period's rows
        self.listeners: list[Callable[[ServoTick], None]] = []
        self._steps: dict[float, int] = {}  # steps_per_period of each dt seen
        self._started = data is not None
        self._compiled: CompiledPeriod | None = None  # the law in compiled code
        self._actuated: CompiledActuatedPeriod | None = None  # ... or inside MuJoCo
        resets = [int(w) for w in RESET_WARNINGS]
        if compiled.enabled() and isinstance(servo, JointServo) and servo.motors.direct:
            try:
                self._compiled = CompiledPeriod(servo, resets)
            except ValueError:  # another layout of MuJoCo's structs: the reference runs
                self._compiled = None
        elif compiled.enabled() and isinstance(servo, ActuatorServo) and servo.direct:
            try:
                self._actuated = CompiledActuatedPeriod(servo, resets)
            except ValueError:  # another layout of MuJoCo's structs: the reference runs
                self._actuated = None

    @property
    def physics_dt(self) -> float:
        """The physics step ``h`` (s): the model's ``opt.timestep``."""
        return float(self._opt.timestep)

    def steps_per_period(self, dt: float) -> int:
        """``n = dt / h``, the physics steps of one control period of ``dt`` s.

        Raises:
            InvalidValueError: ``dt`` is not a whole multiple of the physics step.
        """
        dt, h = check_dt(dt), self.physics_dt
        n = round(dt / h)
        if n < 1 or abs(n * h - dt) > 1e-9 * dt:
            raise InvalidValueError(
                f"the control period dt={dt} s must be a whole multiple of the physics "
                f"step {h} s (model.opt.timestep), e.g. {max(n, 1) * h} s"
            )
        return n

    def _fit(self, configuration: Configuration) -> None:
        """Refuse a configuration of another model (checked once per its data)."""
        if configuration.data is not self._fits:
            check_configuration(self.model, configuration)
            self._fits = configuration.data

    def reset(self, configuration: Configuration) -> None:
        """The arm at rest at ``configuration.q``, the reference there, time 0."""
        self._fit(configuration)
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:] = configuration.q
        mujoco.mj_forward(self.model, self.data)
        self.q_d[:] = configuration.q
        self.qdot_d[:] = 0.0
        self._started = True

    @property
    def tau(self) -> np.ndarray:
        """The torque of the last physics step (N·m), ``(nv,)``."""
        if self._tau_rows is not None:  # a compiled period's, copied at the first read
            self._tau, self._tau_rows = self._tau_rows[1].copy(), None
        return self._tau

    @tau.setter
    def tau(self, value: np.ndarray) -> None:
        self._tau, self._tau_rows = value, None

    def apply(self, configuration: Configuration, qdot: np.ndarray, dt: float) -> None:
        """Velocity mode: hold ``qdot`` (rad/s) for ``dt`` s, the reference integrating
        it from where it is (at the first call, from ``configuration.q`` at rest)."""
        if not self._started:
            self.reset(configuration)
        self._period(configuration, self.q_d, qdot, dt, tick=bool(self.listeners))

    def track(
        self,
        configuration: Configuration,
        q_d: np.ndarray,
        qdot_d: np.ndarray | None,
        dt: float,
    ) -> ServoTick:
        """One control period of ``dt`` s: the reference starts at ``q_d`` (rad) and
        moves at ``qdot_d`` (rad/s; ``None``: 0, position mode); physics under the
        servo; then ``configuration`` at the measured ``q``. Returns the period's
        :class:`~qpik.servo.ServoTick` (also given to the listeners)."""
        if not self._started:
            self.reset(configuration)
        return cast(ServoTick, self._period(configuration, q_d, qdot_d, dt, tick=True))

    def _period(self, configuration, q_d, qdot_d, dt: float, tick: bool) -> ServoTick | None:
        """One control period (:meth:`track`); the :class:`~qpik.servo.ServoTick` is made only when
        asked for (``tick``) — the listeners, or :meth:`track`'s caller."""
        n = self._steps.get(dt) if type(dt) is float else None
        if n is None:
            n = self._steps[dt] = self.steps_per_period(dt)
        nv = self._nv
        if configuration.data is not self._fits:
            self._fit(configuration)
        if q_d is self.q_d and plain_pair(q_d, qdot_d, nv):  # apply(): finite checked next
            qdot_d = cast(np.ndarray, qdot_d).copy()  # q_d, the plant's own, advances
        else:
            q_d = checked_vector(q_d, nv, "q_d")
            qdot_d = np.zeros(nv) if qdot_d is None else checked_vector(qdot_d, nv, "qdot_d")
        saturated = self._run(configuration, q_d, qdot_d, n, tick)
        self.q_d, self.qdot_d = q_d, qdot_d
        if not tick:
            return None
        out = self._tick(cast(np.ndarray, saturated), configuration)
        for listener in self.listeners:
            listener(out)
        return out

    def _run(
        self, configuration: Configuration, q_d: np.ndarray, qdot_d: np.ndarray, steps: int,
        saturation: bool = True,
    ) -> np.ndarray | None:  # fmt: skip
        """``steps`` physics steps, the servo before each; ``q_d`` advances in place by
        ``qdot_d·h`` per step; then ``configuration`` at the measured ``q`` (its
        kinematics). Returns which joints saturated at any step (the compiled period:
        only when asked, ``saturation``). Checks first that ``q_d`` and ``qdot_d``
        (float arrays of nv) are finite: a bad one is named and nothing moves.

        Raises:
            SimulationError: the state is not finite after the period, or MuJoCo
                warned of a bad position, velocity or acceleration during it (it then
                resets the state silently: time and arm back to the start).
        """
        data, servo, h = self.data, self.servo, self.physics_dt
        t0 = float(data.time)
        if self._counters[0] is not data:  # the plant's data was replaced
            check_data(self.model, data)
            self._counters = (data, warning_counters(data))
        if configuration.model.neq == 0 and (self._actuated or self._compiled) is not None:
            saturated: np.ndarray | None
            if self._actuated is not None:
                code, saturated, self.tau = self._actuated.run(
                    data, configuration, q_d, qdot_d, steps
                )  # the configuration's kinematics included, when the state is finite
            else:
                code, saturated, rows = cast(CompiledPeriod, self._compiled).run(
                    data, configuration, q_d, qdot_d, steps, h, saturation
                )
                self._tau_rows = rows  # read as tau when asked for
            if code == BAD_REFERENCE:
                name_bad_reference(q_d, qdot_d, self._nv)
            if code > 0:
                raise reset_error(data, RESET_WARNINGS[code - 1], t0, steps, h)
            if code < 0:
                raise divergence_error(data, t0, h)
            return saturated
        if not finite_pair(q_d, qdot_d):
            name_bad_reference(q_d, qdot_d, self._nv)
        counters = self._counters[1]
        warned = reset_counts(data, counters)
        before = q_d.copy()  # given back if the period fails
        if isinstance(servo, ActuatorServo):
            saturated, self.tau = servo.run(data, q_d, qdot_d, steps)
        else:
            saturated = self._reference_run(q_d, qdot_d, steps)
        for w, was, now in zip(RESET_WARNINGS, warned, reset_counts(data, counters)):
            if now != was:
                q_d[:] = before
                raise reset_error(data, w, t0, steps, h)
        if not (short_finite(data.qpos) and short_finite(data.qvel)):
            q_d[:] = before
            raise divergence_error(data, t0, h)
        configuration.data.qpos[:] = data.qpos
        configuration.update()  # FK, without checking q again
        return saturated

    def _reference_run(self, q_d: np.ndarray, qdot_d: np.ndarray, steps: int) -> np.ndarray:
        """The physics steps of :meth:`_run` in Python, the servo's law before each."""
        model, data, servo, h = self.model, self.data, self.servo, self.physics_dt
        assert isinstance(servo, JointServo)  # an ActuatorServo runs inside MuJoCo
        saturated = np.zeros(model.nv, dtype=bool)
        # Floats for the inner loop: the reference was checked once, in track().
        qd, vd = q_d.tolist(), qdot_d.tolist()
        moving = any(vd)
        direct = servo.motors.direct
        out = qd
        for _ in range(steps):
            out = servo.law(data, qd, vd)
            if direct:
                data.ctrl[:] = out
            else:
                servo.motors.write(data, np.array(out))
            if servo.any_saturated:
                saturated |= servo.saturated
            mujoco.mj_step(model, data)
            if moving:
                qd = [a + h * b for a, b in zip(qd, vd)]
        q_d[:] = qd
        self.tau = np.array(out)
        return saturated

    def _tick(self, saturated: np.ndarray, configuration: Configuration) -> ServoTick:
        d = self.data
        return ServoTick(
            time=float(d.time),
            q=d.qpos.copy(),
            qdot=d.qvel.copy(),
            q_d=self.q_d.copy(),
            qdot_d=self.qdot_d.copy(),
            tau=self.tau.copy(),
            saturated=saturated,
            configuration=configuration,
        )
