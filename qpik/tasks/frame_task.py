"""Pose (or position-only) task on a body, site or geom frame."""

from __future__ import annotations

import math

import mink
import mujoco
import numpy as np

from .. import _so3
from ..configuration import Configuration, frame_id
from ..exceptions import InvalidValueError, TargetNotSetError, UnknownNameError
from ..validation import check_costs, check_scalar, check_vector
from .base import Task

_JAC_FUNC = {"site": mujoco.mj_jacSite, "body": mujoco.mj_jacBody, "geom": mujoco.mj_jacGeom}
_POS_ATTR = {"site": "site_xpos", "body": "xpos", "geom": "geom_xpos"}
_MAT_ATTR = {"site": "site_xmat", "body": "xmat", "geom": "geom_xmat"}


def checked_pose(T: mink.SE3 | np.ndarray, name: str = "T") -> tuple[list, list]:
    """Rotation rows and translation of a pose, as Python floats, after checking it.

    Raises:
        InvalidValueError: not finite, wrong shape, bottom row not ``0 0 0 1``, or the
            rotation block is not a proper rotation (``RᵀR = I`` to 1e-6, det = +1).
    """
    if isinstance(T, mink.SE3):
        M = T.as_matrix()
    else:
        try:
            M = np.asarray(T, dtype=float)
        except (TypeError, ValueError):
            raise InvalidValueError(f"{name} must be a mink.SE3 or a 4x4 array") from None
        if M.shape != (4, 4):
            raise InvalidValueError(f"{name} must be 4x4, got shape {M.shape}")
    # Checked in floats: targets are set every tick by teleop-style loops.
    rows = M.tolist()
    (a, b, c, x), (d, e, f, y), (g, h, i, z), bottom = rows
    if not math.isfinite(a + b + c + d + e + f + g + h + i + x + y + z):
        raise InvalidValueError(f"{name} must be finite, got {rows}")
    if bottom != [0.0, 0.0, 0.0, 1.0]:
        raise InvalidValueError(f"{name} bottom row must be [0, 0, 0, 1], got {bottom}")
    off = max(
        abs(a * a + d * d + g * g - 1.0),
        abs(b * b + e * e + h * h - 1.0),
        abs(c * c + f * f + i * i - 1.0),
        abs(a * b + d * e + g * h),
        abs(a * c + d * f + g * i),
        abs(b * c + e * f + h * i),
    )
    det = a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g)
    if off > 1e-6 or det < 0.0:
        raise InvalidValueError(f"{name} rotation block is not a rotation: {M[:3, :3].tolist()}")
    return [[a, b, c], [d, e, f], [g, h, i]], [x, y, z]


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
    """

    def __init__(
        self,
        frame_name: str,
        frame_type: str = "site",
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
        gain: float = 1.0,
        model: mujoco.MjModel | None = None,
    ):
        if frame_type not in _JAC_FUNC:
            raise UnknownNameError("frame type", frame_type, _JAC_FUNC)
        self.frame_name = str(frame_name)
        self.frame_type = frame_type
        self.position_cost = check_costs(position_cost, 3, "position_cost")
        self.orientation_cost = check_costs(orientation_cost, 3, "orientation_cost")
        self._gain = check_scalar(gain, "gain")
        weights = np.concatenate([self.position_cost, self.orientation_cost])
        for cost in (self.position_cost, self.orientation_cost):
            cost.setflags(write=False)  # the rows are laid out from them: fixed
        self._rows = np.flatnonzero(weights > 0)
        self.dim = len(self._rows)
        self._weights = weights[self._rows]
        self._use_rotation = bool(np.any(self.orientation_cost > 0))
        self._rows_slice = (
            slice(int(self._rows[0]), int(self._rows[-1]) + 1)
            if self.dim and np.all(np.diff(self._rows) == 1)
            else None
        )
        self._has_target = False
        self._p_d = np.zeros(3)
        self._R_d = np.eye(3)
        self._quat_d = np.array([1.0, 0.0, 0.0, 0.0])
        self._velocity = np.zeros(6)
        self._model: mujoco.MjModel | None = None
        self._fid = -1
        if model is not None:
            self.bind(model)

    @property
    def gain(self) -> float:
        """K in 1/s (settable; checked). Costs are fixed at construction."""
        return self._gain

    @gain.setter
    def gain(self, value: float) -> None:
        self._gain = check_scalar(value, "gain")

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
        self._out: tuple | None = None
        self._quat = np.empty(4)
        self._jac_func = _JAC_FUNC[self.frame_type]
        self._pos_attr = _POS_ATTR[self.frame_type]
        self._mat_attr = _MAT_ATTR[self.frame_type]

    def set_target(
        self, T_world_target: mink.SE3 | np.ndarray, velocity: np.ndarray | None = None
    ) -> None:
        """Set the target pose and an optional feedforward twist.

        Args:
            T_world_target: Target pose in the world frame (``mink.SE3`` or 4×4).
            velocity: Feedforward twist ``(v, ω)`` of the target in the world frame,
                m/s and rad/s (6-vector); ``None`` means a resting target.
        """
        R, p = checked_pose(T_world_target, "T_world_target")
        if velocity is None:
            omega = False
        else:
            v = check_vector(velocity, 6, "velocity")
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

    def set_target_from_configuration(self, configuration: Configuration) -> None:
        """Set the target to the frame's current pose (resting)."""
        self.bind(configuration.model)
        R, p = self._pose(configuration)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        self.set_target(T)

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

    def _rotation_error(self) -> tuple[float, float, float]:
        """:math:`e_R = \\log(R_d R^T)` (rad) of the attached frame, from quaternions in
        floats (this runs every tick)."""
        quat = self._quat
        mujoco.mju_mat2Quat(quat, self._xmat)
        w, a, bq, c = quat.tolist()
        dw, da, db, dc = self._quat_d_list
        ew = dw * w + da * a + db * bq + dc * c  # q_d ⊗ conj(q)
        ex = -dw * a + da * w - db * c + dc * bq
        ey = -dw * bq + da * c + db * w - dc * a
        ez = -dw * c - da * bq + db * a + dc * w
        if ew < 0.0:  # the shorter way round
            ew, ex, ey, ez = -ew, -ex, -ey, -ez
        sn = math.sqrt(ex * ex + ey * ey + ez * ez)
        f = 2.0 * math.atan2(sn, ew) / sn if sn > 1e-12 else 2.0 / ew
        return f * ex, f * ey, f * ez

    def _full(self, configuration: Configuration, A: np.ndarray, b: np.ndarray) -> None:
        """Rows ``J`` and ``v*`` of the kept coordinates, weighted, into ``A``/``b``."""
        data = configuration.data
        if data is not self._data:
            self._attach(data)
        out = self._out
        if out is None or out[0] is not A or out[1] is not b:
            self._route(A, b)
            out = self._out
        _, _, direct, jacp, jacr, v = out
        rotation = self._use_rotation
        self._jac_func(self._model, data, jacp, self._jacr_raw if rotation else None, self._fid)
        K = self._gain
        x, y, z = self._xpos.tolist()
        pd, vd = self._p_d_list, self._vel_list
        v[:3] = (K * (pd[0] - x) + vd[0], K * (pd[1] - y) + vd[1], K * (pd[2] - z) + vd[2])
        if rotation:
            ex, ey, ez = self._rotation_error()
            Jr_inv = _so3.right_jacobian_inv_xyz(ex, ey, ez)
            np.matmul(Jr_inv, self._jacr_raw, out=self._jac[3:] if jacr is None else jacr)
            if self._has_omega:  # J_l⁻¹(e) = J_r⁻¹(e)ᵀ
                np.matmul(Jr_inv.T, self._velocity[3:], out=v[3:])
                v[3:] += (K * ex, K * ey, K * ez)
            else:
                v[3:] = (K * ex, K * ey, K * ez)
        if not direct:
            w, rows = self._weights, self._rows_slice
            if rows is not None:
                np.multiply(self._jac[rows], w[:, None], out=A)
                np.multiply(self._v[rows], w, out=b)
            else:
                A[:] = self._jac[self._rows] * w[:, None]
                b[:] = self._v[self._rows] * w

    def fill(self, configuration: Configuration, dt: float, A: np.ndarray, b: np.ndarray) -> None:
        self._full(configuration, A, b)

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        """``[p_d − p, log(R_d Rᵀ)]`` restricted to the rows with nonzero cost."""
        self.prepare(configuration)
        if configuration.data is not self._data:
            self._attach(configuration.data)
        e = np.concatenate([self._p_d - self._xpos, self._rotation_error()])
        return e[self._rows]

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        """Rows ``[J_p; J_r⁻¹(e_R) J_ω]`` with nonzero cost (``dim×nv``)."""
        self.prepare(configuration)
        A, b = np.empty((self.dim, configuration.model.nv)), np.empty(self.dim)
        self._full(configuration, A, b)
        self._out = None
        return A / self._weights[:, None]

    def __repr__(self) -> str:
        return (
            f"FrameTask({self.frame_name!r}, {self.frame_type!r}, "
            f"position_cost={self.position_cost.tolist()}, "
            f"orientation_cost={self.orientation_cost.tolist()}, gain={self.gain})"
        )
