r"""One frame's pose in another's: an object held between two hands, a tool kept at a
pose relative to a moving base."""

from __future__ import annotations

import mink
import mujoco
import numpy as np
from mink.constants import FRAME_TO_JAC_FUNC, FRAME_TO_POS_ATTR, FRAME_TO_XMAT_ATTR

from .. import so3
from ..configuration import FRAME_TYPES, Configuration, frame_id
from ..exceptions import TargetNotSetError, UnknownNameError
from ..pose import checked_pose
from ..validation import check_costs
from .base import Task


class RelativeFrameTask(Task):
    r"""Pull the pose of ``frame`` in ``root``'s frame toward a target :math:`T_d`.

    With :math:`(R_a, p_a)` and :math:`(R_b, p_b)` the world poses of the frame and of
    the root, the relative pose is :math:`R = R_b^T R_a`, :math:`p = R_b^T (p_a - p_b)`,
    and the error, in the root's frame, is :math:`e = [p_d - p,\ \log(R_d R^T)]` (m,
    rad) — :class:`~qpik.FrameTask`'s decoupled error with the root in place of the
    world. Its Jacobian :math:`J = -\partial e/\partial q` is

    .. math::

        J_p = R_b^T\big(J_{v,a} - J_{v,b} + [p_a - p_b]_\times J_{\omega,b}\big), \qquad
        J_R = J_r^{-1}(e_R)\, R_b^T (J_{\omega,a} - J_{\omega,b}),

    from MuJoCo's Jacobians of both frames (the root moving is part of it, so two arms
    both move to keep the relative pose).

    Args:
        frame_name, frame_type: The frame whose pose is controlled.
        root_name, root_type: The frame it is expressed in.
        position_cost: Weight of the position rows, a scalar or a 3-vector ≥ 0 (1/m);
            0 drops a row.
        orientation_cost: Weight of the orientation rows (1/rad), likewise.
        gain: K ≥ 0 (1/s).
        name: Optional task name.
    """

    can_be_singular = True

    def __init__(
        self,
        frame_name: str,
        frame_type: str,
        root_name: str,
        root_type: str,
        position_cost: float | np.ndarray = 1.0,
        orientation_cost: float | np.ndarray = 1.0,
        gain: float = 1.0,
        name: str | None = None,
    ):
        super().__init__(gain, name)
        for kind in (frame_type, root_type):
            if kind not in FRAME_TYPES:
                raise UnknownNameError("frame type", kind, FRAME_TYPES)
        self.frame_name, self.frame_type = str(frame_name), frame_type
        self.root_name, self.root_type = str(root_name), root_type
        weights = np.concatenate(
            [
                check_costs(position_cost, 3, "position_cost"),
                check_costs(orientation_cost, 3, "orientation_cost"),
            ]
        )
        self._rows = np.flatnonzero(weights > 0)
        self.dim = len(self._rows)
        self._weights = weights[self._rows]
        self._T_d: np.ndarray | None = None
        self._model: mujoco.MjModel | None = None
        self._ids = (-1, -1)

    @property
    def weights(self) -> np.ndarray:
        """Weights of the kept rows."""
        return self._weights.copy()

    def bind(self, model: mujoco.MjModel) -> None:
        if model is not self._model:
            self._ids = (
                frame_id(model, self.frame_name, self.frame_type),
                frame_id(model, self.root_name, self.root_type),
            )
            self._model = model

    def set_target(self, T_root_frame: mink.SE3 | np.ndarray) -> None:
        """Set the target pose of the frame in the root's frame (``mink.SE3`` or 4×4, m).

        Raises:
            InvalidValueError: not a rigid transform (the target is then left as it was).
        """
        R, p = checked_pose(T_root_frame, "T_root_frame")
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        self._T_d = T

    def set_target_from_configuration(self, configuration: Configuration) -> None:
        """Hold the relative pose the two frames have now."""
        self.bind(configuration.model)
        R, p = self._relative(configuration)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, p
        self._T_d = T

    @property
    def has_target(self) -> bool:
        """Whether a target is set."""
        return self._T_d is not None

    @property
    def target(self) -> np.ndarray | None:
        """The target pose of the frame in the root's frame (4×4, a copy), or None."""
        return None if self._T_d is None else self._T_d.copy()

    def prepare(self, configuration: Configuration) -> None:
        self.bind(configuration.model)
        if self._T_d is None:
            raise TargetNotSetError(
                "RelativeFrameTask: call set_target(T_root_frame) before solving"
            )

    def _pose(self, configuration: Configuration, which: int) -> tuple[np.ndarray, np.ndarray]:
        kind = self.frame_type if which == 0 else self.root_type
        i, data = self._ids[which], configuration.data
        R = getattr(data, FRAME_TO_XMAT_ATTR[kind])[i].reshape(3, 3)
        return R, getattr(data, FRAME_TO_POS_ATTR[kind])[i]

    def _relative(self, configuration: Configuration) -> tuple[np.ndarray, np.ndarray]:
        (R_a, p_a), (R_b, p_b) = self._pose(configuration, 0), self._pose(configuration, 1)
        return R_b.T @ R_a, R_b.T @ (p_a - p_b)

    def _full_error(self, configuration: Configuration) -> np.ndarray:
        R, p = self._relative(configuration)
        assert self._T_d is not None  # prepare() checked it
        rotation = mink.SO3.from_matrix(self._T_d[:3, :3]) @ mink.SO3.from_matrix(R).inverse()
        return np.concatenate([self._T_d[:3, 3] - p, rotation.log()])

    def compute_error(self, configuration: Configuration) -> np.ndarray:
        self.prepare(configuration)
        return self._full_error(configuration)[self._rows]

    def compute_jacobian(self, configuration: Configuration) -> np.ndarray:
        self.prepare(configuration)
        model, data = configuration.model, configuration.data
        jac = []
        for which, kind in ((0, self.frame_type), (1, self.root_type)):
            jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
            FRAME_TO_JAC_FUNC[kind](model, data, jacp, jacr, self._ids[which])
            jac.append((jacp, jacr))
        (Jv_a, Jw_a), (Jv_b, Jw_b) = jac
        (R_b, p_b), (_, p_a) = self._pose(configuration, 1), self._pose(configuration, 0)
        J_p = R_b.T @ (Jv_a - Jv_b + _skew(p_a - p_b) @ Jw_b)
        e_R = self._full_error(configuration)[3:]
        J_R = so3.right_jacobian_inv(e_R) @ R_b.T @ (Jw_a - Jw_b)
        return np.vstack([J_p, J_R])[self._rows]

    def __repr__(self) -> str:
        name = f", name={self.name!r}" if self.name else ""
        return (
            f"RelativeFrameTask({self.frame_name!r} in {self.root_name!r}, gain={self.gain}{name})"
        )


def _skew(v: np.ndarray) -> np.ndarray:
    """The matrix of ``v ×``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
