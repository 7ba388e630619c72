"""MuJoCo's kinematics of one frame for N configurations of one model, stacked.

Per member, on one scratch ``MjData``: ``qpos`` set, ``mj_kinematics`` + ``mj_comPos``
(what mink's ``Configuration.update`` runs), the frame's Jacobians (``mj_jacSite`` /
``mj_jacBody`` / ``mj_jacGeom``) written straight into the stacked array, and the
frame's rotation matrix. Everything after this is array arithmetic over all members at
once (:mod:`qpik.batch.rows`).
"""

from __future__ import annotations

import mujoco
import numpy as np
from mink.constants import FRAME_TO_JAC_FUNC as _JAC
from mink.constants import FRAME_TO_POS_ATTR as _POS
from mink.constants import FRAME_TO_XMAT_ATTR as _MAT

from ..configuration import frame_id


class FrameKinematics:
    """Stacked pose and Jacobian of one frame.

    Args:
        model: MuJoCo model.
        frame_name, frame_type: The frame ("site", "body" or "geom"; an unknown name
            raises InvalidFrameError listing the model's).
    """

    _views: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # per member: Jp, Jr, pose row
    _pos: np.ndarray  # the frame's position and rotation in the scratch data
    _mat: np.ndarray

    def __init__(self, model: mujoco.MjModel, frame_name: str, frame_type: str = "site"):
        self.model = model
        self.frame = (frame_name, frame_type)
        self._id = frame_id(model, frame_name, frame_type)
        self._data: mujoco.MjData | None = None  # made at the first compute
        self._jac = _JAC[frame_type]
        self._pose, self._J, self._views = np.empty((0, 12)), np.empty((0, 6, model.nv)), []

    def compute(self, Q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(p (N, 3) m, R (N, 3, 3), J (N, 6, nv))`` at the configurations ``Q``
        (N × nq): the frame's world position, rotation matrix, and MuJoCo's
        world-aligned Jacobian, translational rows first — views on this object's
        buffers, overwritten by the next call (use or copy them first)."""
        m, d, fid, jac = self.model, self._scratch(), self._id, self._jac
        n = len(Q)
        pose, J, views = self._buffers(n)  # per member: p, then R's rows; J
        kinematics, com = mujoco.mj_kinematics, mujoco.mj_comPos
        qpos, pos, mat = d.qpos, self._pos, self._mat
        for q, (Jp, Jr, row) in zip(Q, views):
            qpos[:] = q
            kinematics(m, d)
            com(m, d)
            jac(m, d, Jp, Jr, fid)
            row[:3] = pos
            row[3:] = mat
        return pose[:, :3], pose[:, 3:].reshape(n, 3, 3), J

    def _scratch(self) -> mujoco.MjData:
        """The scratch data of :meth:`compute`, made at its first call (an ``MjData``
        costs as much as hundreds of members' kinematics, and a batch on the compiled
        path needs none)."""
        if self._data is None:
            self._data = mujoco.MjData(self.model)
            frame = self.frame[1]
            self._pos = getattr(self._data, _POS[frame])[self._id]
            self._mat = getattr(self._data, _MAT[frame])[self._id]
        return self._data

    def _buffers(self, n: int) -> tuple[np.ndarray, np.ndarray, list]:
        """The first ``n`` members' pose rows and Jacobians, and every member's views on
        them (made once for the largest ``n`` seen: a view costs as much as a MuJoCo
        call's share of the loop)."""
        if n > len(self._pose):
            self._pose, self._J = np.empty((n, 12)), np.empty((n, 6, self.model.nv))
            self._views = [(J[:3], J[3:], row) for J, row in zip(self._J, self._pose)]
        return self._pose[:n], self._J[:n], self._views
