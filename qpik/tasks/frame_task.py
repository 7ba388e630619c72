"""Pose (or position-only) task on a body, site or geom frame.

:class:`FrameTask` stays one module: it is one class, whose per-tick fast path
(:meth:`~FrameTask.fill`: the rows in floats, straight into the problem) and whose plain
NumPy and mink reference (:meth:`~FrameTask.compute_error`, ``compute_jacobian``,
``compute_feedforward``) read the same target buffers and the same bound frame, and the
reference is what the fast path must equal.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, cast

import mink
import mujoco
import numpy as np
from mink.constants import FRAME_TO_JAC_FUNC, FRAME_TO_POS_ATTR, FRAME_TO_XMAT_ATTR

from .. import so3
from ..configuration import FRAME_TYPES, Configuration, frame_id
from ..exceptions import InvalidValueError, TargetNotSetError, UnknownNameError
from ..pose import checked_pose
from ..validation import as_float_array, check_costs, check_vector
from .base import Task, layout_changed

if TYPE_CHECKING:
    from typing import TypeAlias

    # FrameTask._route's decision: (A, b, direct, jacp, jacr, v).
    _Route: TypeAlias = tuple[
        np.ndarray, np.ndarray, bool, np.ndarray, np.ndarray | None, np.ndarray
    ]


class FrameTask(Task):
    r"""Drive a frame to a target pose, with decoupled world-frame errors.

    Errors (world frame): position :math:`e_p = p_d - p` (m), orientation
    :math:`e_R = \log(R_d R^T)` (rad). Their exact rates are
    :math:`\dot e_p = v_d - J_p\dot q` and
    :math:`\dot e_R = J_l^{-1}(e_R)\,\omega_d - J_r^{-1}(e_R)\,J_\omega \dot q`,
    with :math:`J_p, J_\omega` MuJoCo's world-aligned Jacobians of the frame. The task
    rows are therefore

    .. math::

        J = \begin{bmatrix} J_p \\ J_r^{-1}(e_R) J_\omega \end{bmatrix},\quad
        v^* = \begin{bmatrix} v_d + K e_p \\ J_l^{-1}(e_R)\,\omega_d + K e_R \end{bmatrix},

    and :math:`J_r^{-1}(0) = I`, so at small orientation error the rotational rows
    are MuJoCo's :math:`J_\omega`. With ``orientation_cost=0`` the task is position
    only and reproduces the tutorial exactly: :math:`\dot q` meets
    :math:`J_p \dot q = \dot x_d + K (x_d - f(q))`.

    Args:
        frame_name: Name of the frame in the model.
        frame_type: "site", "body" or "geom".
        position_cost: Weight of the position rows, scalar or 3-vector ≥ 0 (1/m).
        orientation_cost: Weight of the orientation rows, scalar or 3-vector ≥ 0
            (1/rad). 0 makes a position-only task.
        gain: Proportional gain K ≥ 0 on the error (1/s).
        model: Optional model, to check the frame name at construction.
        name: Optional task name.
    """

    can_be_singular = True

    def __init__(
        self,
        frame_name: str,
        frame_type: str = "site",
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
        gain: float = 1.0,
        model: mujoco.MjModel | None = None,
        name: str | None = None,
    ):
        super().__init__(gain, name)
        if frame_type not in FRAME_TYPES:
            raise UnknownNameError("frame type", frame_type, FRAME_TYPES)
        self.frame_name = str(frame_name)
        self.frame_type = frame_type
        self.dim = 0
        self._set_costs(
            check_costs(position_cost, 3, "position_cost"),
            check_costs(orientation_cost, 3, "orientation_cost"),
        )
        self._has_target = False
        self._p_d = np.zeros(3)
        self._R_d = np.eye(3)
        self._quat_d = np.array([1.0, 0.0, 0.0, 0.0])
        self._velocity = np.zeros(6)
        self._has_omega = False  # whether the feedforward has an angular part
        # A compiled set_target of 4 × 4 targets (given by a compiled tick: use_compiled).
        self._write_pose: Any = None
        self._pose_table: np.ndarray | None = None
        self._resting: np.ndarray | None = None
        self._p_d_list: list[float] | None = None  # the target as floats, for fill
        self._quat_d_list: list[float] = [1.0, 0.0, 0.0, 0.0]
        self._vel_list: list[float] = [0.0, 0.0, 0.0]
        self._model: mujoco.MjModel | None = None
        self._fid = -1
        if model is not None:
            self.bind(model)

    # -- costs ----------------------------------------------------------------------
    def _set_costs(self, position_cost: np.ndarray, orientation_cost: np.ndarray) -> None:
        for cost in (position_cost, orientation_cost):
            cost.setflags(write=False)  # changed through the setters only
        self.position_cost, self.orientation_cost = position_cost, orientation_cost
        weights = np.concatenate([position_cost, orientation_cost])
        rows = np.flatnonzero(weights > 0)
        if len(rows) != self.dim:
            layout_changed()  # problems laid out for the old row count are rebuilt
        rows.setflags(write=False)  # read through kept_rows
        self._rows = rows
        self.dim = len(rows)
        self._weights = weights[rows]
        self._use_rotation = bool(np.any(orientation_cost > 0))
        self._rows_slice = (
            slice(int(rows[0]), int(rows[-1]) + 1)
            if self.dim and np.all(np.diff(rows) == 1)
            else None
        )
        self._out: _Route | None = None  # re-route the rows on the next fill

    def set_position_cost(self, position_cost: float | np.ndarray) -> None:
        """Weight of the position rows, scalar or 3-vector ≥ 0 (1/m); 0 drops them."""
        self._set_costs(check_costs(position_cost, 3, "position_cost"), self.orientation_cost)

    def set_orientation_cost(self, orientation_cost: float | np.ndarray) -> None:
        """Weight of the orientation rows, scalar or 3-vector ≥ 0 (1/rad); 0 drops them."""
        self._set_costs(self.position_cost, check_costs(orientation_cost, 3, "orientation_cost"))

    @property
    def weights(self) -> np.ndarray:
        """Weights of the kept rows, ``[position_cost, orientation_cost]`` without zeros."""
        return self._weights.copy()

    @property
    def kept_rows(self) -> np.ndarray:
        """Which of the six rows ``[position xyz, orientation xyz]`` are kept (the
        nonzero costs), ascending (read-only)."""
        return self._rows

    @property
    def uses_rotation(self) -> bool:
        """Whether an orientation row is kept (else the task is position-only)."""
        return self._use_rotation

    @property
    def target_rotation(self) -> np.ndarray | None:
        """The target's rotation ``R_d`` (3×3, read-only view), or None before
        :meth:`set_target`."""
        if not self._has_target:
            return None
        view = self._R_d.view()
        view.setflags(write=False)
        return view

    # -- set-up -------------------------------------------------------------------
    def bind(self, model: mujoco.MjModel) -> None:
        """Resolve the frame in ``model`` (raises InvalidFrameError listing names)."""
        if self._model is model:
            return
        self._fid = frame_id(model, self.frame_name, self.frame_type)
        self._model = model
        self._jac = np.zeros((6, model.nv))
        self._jacr_raw = np.zeros((3, model.nv))
        self._v = np.zeros(6)
        self._data = None
        self._out = None
        self._quat = np.empty(4)
        self._Jr_inv = np.empty((3, 3))
        self._Jr_inv_flat = self._Jr_inv.reshape(-1)  # a view: entries written here
        self._jac_func = FRAME_TO_JAC_FUNC[self.frame_type]
        self._pos_attr = FRAME_TO_POS_ATTR[self.frame_type]
        self._mat_attr = FRAME_TO_XMAT_ATTR[self.frame_type]

    def set_target(
        self,
        T_world_target: mink.SE3 | np.ndarray,
        velocity: np.ndarray | tuple[np.ndarray, np.ndarray] | None = None,
    ) -> None:
        """Set the target pose and an optional feedforward twist.

        Args:
            T_world_target: Target pose in the world frame (``mink.SE3`` or 4×4).
            velocity: Feedforward twist of the target in the world frame: its linear
                velocity v (m/s) and angular velocity ω (rad/s), either as the pair
                ``(v, ω)`` of 3-vectors or as one 6-vector ``[v, ω]``; ``None`` means a
                resting target.

        Raises:
            InvalidValueError: a pose that is not a rigid transform, or a velocity of
                another shape or not finite (the target is then left as it was).
        """
        if self._write_pose is not None and self._compiled_target(T_world_target, velocity):
            return
        T = T_world_target
        R, p = checked_pose(T, "T_world_target")
        if velocity is None:
            omega = False
        else:
            v = _twist(velocity)
            omega = bool(v[3] != 0.0 or v[4] != 0.0 or v[5] != 0.0)
        # All checked: now write (into the task's own buffers, no new arrays per call).
        self._R_d[...] = R
        self._p_d[...] = p
        mujoco.mju_mat2Quat(self._quat_d, self._R_d.reshape(-1))
        if velocity is None:
            self._velocity.fill(0.0)
        else:
            self._velocity[...] = v
        self._p_d_list = p
        self._vel_list = self._velocity[:3].tolist()
        self._quat_d_list = self._quat_d.tolist()
        self._has_omega = omega
        self._has_target = True

    def use_compiled(self, write_pose: Any, table: np.ndarray, resting: np.ndarray) -> None:
        """Set float 4 × 4 targets (and 6-vector twists) by ``write_pose(T, V, table)``
        from now on: compiled code that checks them as :meth:`set_target` does and
        writes the same floats into this task's target buffers (``table`` their
        addresses; ``resting``, the ``V`` of no twist), returning 0 when it refused, 2
        for a twist with an angular part, else 1 (``qpik.compiled.pose_target``; a
        compiled tick gives it to its frame tasks). Any other target, or one it
        refuses, is set in Python."""
        self._write_pose, self._pose_table, self._resting = write_pose, table, resting

    def _compiled_target(self, T: object, velocity: object) -> bool:
        """Whether the compiled writer took this target (arrays of the type it is
        compiled for: float64, C-contiguous, aligned, writeable)."""
        V = self._resting if velocity is None else velocity
        if not (
            type(T) is np.ndarray and T.dtype == np.float64 and T.shape == (4, 4)
            and T.flags.carray and type(V) is np.ndarray and V.dtype == np.float64
            and (V.shape == (6,) or velocity is None) and V.flags.carray
        ):  # fmt: skip
            return False
        code = self._write_pose(T, V, self._pose_table)
        if code:
            self._p_d_list = None  # the reference rows' floats: made when first read
            self._has_omega, self._has_target = code == 2, True
        return bool(code)

    def __getstate__(self) -> dict:
        """The state a copy or a pickle takes: without the compiled set_target, whose
        table holds the addresses of this task's own buffers."""
        state = self.__dict__.copy()
        state["_write_pose"] = state["_pose_table"] = state["_resting"] = None
        return state

    def set_target_from_configuration(self, configuration: Configuration) -> None:
        """Set the target to the frame's current pose (resting)."""
        self.bind(configuration.model)
        R, p = self._pose(configuration)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        self.set_target(T)

    @property
    def has_target(self) -> bool:
        """Whether :meth:`set_target` was called."""
        return self._has_target

    @property
    def target(self) -> mink.SE3 | None:
        """Target pose ``T_world_target``, or None before :meth:`set_target`."""
        if not self._has_target:
            return None
        return mink.SE3.from_rotation_and_translation(
            mink.SO3.from_matrix(self._R_d.copy()), self._p_d.copy()
        )

    @property
    def target_velocity(self) -> np.ndarray:
        """Feedforward twist ``(v, ω)`` in m/s, rad/s (copy)."""
        return self._velocity.copy()

    # -- per tick -------------------------------------------------------------------
    def _pose(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        data = configuration.data
        p = getattr(data, self._pos_attr)[self._fid]
        R = getattr(data, self._mat_attr)[self._fid].reshape(3, 3)
        return R, p

    def prepare(self, configuration: Configuration) -> None:
        """Bind to the configuration's model and check that a target is set."""
        if configuration.model is not self._model:
            self.bind(configuration.model)
        if not self._has_target:
            raise TargetNotSetError(
                f"FrameTask on {self.frame_type} {self.frame_name!r}: call set_target() "
                "or set_target_from_configuration() before solving"
            )

    def _attach(self, data: mujoco.MjData) -> None:
        """Cache views on this data's pose of the frame (rows of MuJoCo's arrays)."""
        self._data = data
        self._xpos = getattr(data, self._pos_attr)[self._fid]
        self._xmat = getattr(data, self._mat_attr)[self._fid]

    def _route(self, A: np.ndarray, b: np.ndarray) -> None:
        """Decide where this tick's rows are computed: straight into the solver's
        ``A``/``b`` when every row is kept with unit weight, else in own buffers."""
        direct = self.dim in (3, 6) and self._rows_slice == slice(0, self.dim)
        direct = direct and bool(np.all(self._weights == 1.0))
        if direct:
            jacp, v = A[:3], b
            jacr = A[3:] if self.dim == 6 else None
        else:
            jacp, jacr, v = self._jac[:3], self._jac[3:], self._v
        self._out = (A, b, direct, jacp, jacr, v)

    def _full(self, configuration: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        """Rows ``J`` and ``v*`` of the kept coordinates, weighted, into ``A``/``b``."""
        data = configuration.data
        if data is not self._data:
            self._attach(data)
        out = self._out
        if out is None or out[0] is not A or out[1] is not b:
            self._route(A, b)
            out = cast("_Route", self._out)
        _, _, direct, jacp, jacr, v = out
        rotation = self._use_rotation
        self._jac_func(self._model, data, jacp, self._jacr_raw if rotation else None, self._fid)
        K = self._gain
        x, y, z = self._xpos.tolist()
        if self._p_d_list is None:  # a compiled set_target wrote the buffers only
            self._p_d_list, self._quat_d_list = self._p_d.tolist(), self._quat_d.tolist()
            self._vel_list = self._velocity[:3].tolist()
        pd, vd = self._p_d_list, self._vel_list
        vx, vy, vz = K * (pd[0] - x) + vd[0], K * (pd[1] - y) + vd[1], K * (pd[2] - z) + vd[2]
        if rotation:
            mujoco.mju_mat2Quat(self._quat, self._xmat)
            ex, ey, ez = so3.rotation_error_xyz(self._quat_d_list, self._quat.tolist())
            self._Jr_inv_flat[:] = so3.right_jacobian_inv_entries(ex, ey, ez)
            Jr_inv = self._Jr_inv
            # J_r⁻¹ J_ω by MuJoCo's mju_mulMatMat: one thin call, cheaper than np.matmul.
            mujoco.mju_mulMatMat(self._jac[3:] if jacr is None else jacr, Jr_inv, self._jacr_raw)
            if self._has_omega:  # J_l⁻¹(e) = J_r⁻¹(e)ᵀ
                wx, wy, wz = (Jr_inv.T @ self._velocity[3:]).tolist()
                v[:] = (vx, vy, vz, wx + K * ex, wy + K * ey, wz + K * ez)
            else:
                v[:] = (vx, vy, vz, K * ex, K * ey, K * ez)
        else:
            v[:3] = (vx, vy, vz)
        if not direct:
            w, rows = self._weights, self._rows_slice
            if rows is not None:
                np.multiply(self._jac[rows], w[:, None], out=A)
                np.multiply(self._v[rows], w, out=b)
            else:
                A[:] = self._jac[self._rows] * w[:, None]
                b[:] = self._v[self._rows] * w

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        """Fast path of :meth:`Task.fill` (held equal to it by a test): rows written in
        floats, straight into the problem when every row is kept with unit weight."""
        self._full(configuration, A, b)

    # -- the reference quantities (plain NumPy and mink; not on the per-tick path) -------
    def _reference_error_rotation(self, configuration: Configuration) -> np.ndarray:
        R = getattr(configuration.data, self._mat_attr)[self._fid].reshape(3, 3)
        return (mink.SO3.from_matrix(self._R_d) @ mink.SO3.from_matrix(R).inverse()).log()

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        """``[p_d − p, log(R_d Rᵀ)]`` (m, rad) restricted to the rows with nonzero cost."""
        self.prepare(configuration)
        p = getattr(configuration.data, self._pos_attr)[self._fid]
        e = np.concatenate([self._p_d - p, self._reference_error_rotation(configuration)])
        return e[self._rows]

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        """Rows ``[J_p; J_r⁻¹(e_R) J_ω]`` with nonzero cost (``dim×nv``)."""
        self.prepare(configuration)
        model = configuration.model
        jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
        self._jac_func(model, configuration.data, jacp, jacr, self._fid)
        Jr_inv = so3.right_jacobian_inv(self._reference_error_rotation(configuration))
        return np.vstack([jacp, Jr_inv @ jacr])[self._rows]

    def compute_feedforward(self, configuration: Configuration) -> np.ndarray:
        """``[v_d; J_l⁻¹(e_R) ω_d]`` (m/s, rad/s) of the kept rows."""
        self.prepare(configuration)
        Jl_inv = so3.right_jacobian_inv(self._reference_error_rotation(configuration)).T
        ff = np.concatenate([self._velocity[:3], Jl_inv @ self._velocity[3:]])
        return ff[self._rows]

    def __repr__(self) -> str:
        return (
            f"FrameTask({self.frame_name!r}, {self.frame_type!r}, "
            f"position_cost={self.position_cost.tolist()}, "
            f"orientation_cost={self.orientation_cost.tolist()}, gain={self.gain}"
            + (f", name={self.name!r})" if self.name else ")")
        )


def _twist(velocity: object) -> np.ndarray:
    """The 6-vector ``[v, ω]`` of a feedforward given as the pair ``(v, ω)`` of
    3-vectors (a 2-sequence, or a 2×3 array) or as a 6-vector."""
    if isinstance(velocity, (tuple, list)) and len(velocity) == 2:
        v = check_vector(velocity[0], 3, "velocity's v (m/s)")
        w = check_vector(velocity[1], 3, "velocity's ω (rad/s)")
        return np.concatenate([v, w])
    arr = as_float_array(velocity, "velocity", copy=False)  # check_vector copies
    if arr.shape == (2, 3):
        arr = arr.reshape(6)
    if arr.shape != (6,):
        raise InvalidValueError(
            "velocity must be the pair (v, ω) of 3-vectors (m/s, rad/s) or one 6-vector "
            f"[v, ω], got shape {arr.shape}"
        )
    return check_vector(arr, 6, "velocity")
