"""The joint space of the whole-configuration search: the joint ranges, whether every
joint is a hinge or a slide (the fast paths' models), the hinges that wrap (an angle
and the same angle ± 2π are one pose), and the joints that do not move the frame."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from ..configuration import JOINT_QPOS, frame_body, has_scalar_joints
from ..limits import ConfigurationLimit

__all__ = ["Wrap", "has_scalar_joints", "held_qpos", "ranges"]


def held_qpos(model: mujoco.MjModel, frame_name: str, frame_type: str) -> np.ndarray:
    """The ``qpos`` entries of the joints that cannot move the frame — those not on the
    path from its body to the world (a gripper's fingers for a tool frame, the other arm
    of a two-arm robot), ascending. The search holds them at the start: drawn at random
    they would make one solution look like many."""
    body = frame_body(model, frame_name, frame_type)
    chain = set()
    while body > 0:
        chain.add(body)
        body = int(model.body_parentid[body])
    held = [
        a
        for j in range(model.njnt)
        if int(model.jnt_bodyid[j]) not in chain
        for a in range(
            int(model.jnt_qposadr[j]),
            int(model.jnt_qposadr[j]) + JOINT_QPOS[int(model.jnt_type[j])],
        )
    ]
    return np.array(held, dtype=int)


def ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """``(q_min, q_max)`` over ``qpos`` (rad, m): the limited hinges' and slides' ranges,
    ``∓inf`` elsewhere (ball and free joints' entries included)."""
    limit = ConfigurationLimit(model)
    lo, hi = np.full(model.nq, -np.inf), np.full(model.nq, np.inf)
    lo[limit.qpos_indices], hi[limit.qpos_indices] = limit.q_min, limit.q_max
    return lo, hi


class Wrap:
    r"""The hinges whose range spans at least 2π (or that are unlimited): an angle and
    the same angle ± 2π are one pose, so these joints can be kept in the window
    :math:`c \pm \pi` around their range's centre :math:`c`, which their range contains
    — then a step meets their range only when it exceeds π.

    Attributes:
        mask: Over ``qpos``, the wrapping hinges.
    """

    def __init__(self, model: mujoco.MjModel):
        self.mask = np.zeros(model.nq, dtype=bool)
        centre = np.zeros(model.nq)
        for j in range(model.njnt):
            if int(model.jnt_type[j]) != int(mujoco.mjtJoint.mjJNT_HINGE):
                continue
            lo, hi = model.jnt_range[j]
            a = model.jnt_qposadr[j]
            if not model.jnt_limited[j]:
                self.mask[a] = True
            elif hi - lo >= 2.0 * math.pi - 1e-9:
                self.mask[a], centre[a] = True, 0.5 * (lo + hi)
        self._idx = np.flatnonzero(self.mask)
        self._centre = centre[self._idx]
        self._lo, self._hi = ranges(model)

    def __bool__(self) -> bool:
        return bool(self.mask.any())

    @property
    def windows(self) -> list[tuple[int, float]]:
        """``(qpos index, centre c)`` of each wrapping hinge (rad)."""
        return list(zip(self._idx.tolist(), self._centre.tolist()))

    def central(self, q: np.ndarray) -> None:
        """Move the wrapping joints of ``q`` (in place) into their windows ``c ± π``."""
        i, c = self._idx, self._centre
        w = q[i] - c
        w += math.pi
        np.remainder(w, 2.0 * math.pi, out=w)
        w += c - math.pi
        q[i] = w

    def central_rows(self, Q: np.ndarray) -> None:
        """:meth:`central` on every row of ``Q`` (N × nq), in place."""
        i, c = self._idx, self._centre
        Q[:, i] = c + np.remainder(Q[:, i] - c + math.pi, 2.0 * math.pi) - math.pi

    def nearest(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """``q`` with each wrapping joint at its angle ± 2πk nearest ``reference``'s
        (inside ``reference ± π``), moved by 2π back into the range where that left it."""
        return self.nearest_rows(q[None], reference[None])[0]

    def nearest_one(self, q: np.ndarray, reference: np.ndarray) -> np.ndarray:
        """:meth:`nearest` in floats (a new array; the same numbers: Python's float ``%``
        is NumPy's ``remainder``) — one configuration, as the search returns it."""
        out = q.copy()
        if not len(self._idx):
            return out
        lo, hi, two_pi = self._lo.tolist(), self._hi.tolist(), 2.0 * math.pi
        qs, rs = q.tolist(), reference.tolist()
        for i in self._idx.tolist():
            r = rs[i]
            w = r + (qs[i] - r + math.pi) % two_pi - math.pi
            if w < lo[i]:
                w = w + two_pi
            elif w > hi[i]:
                w = w - two_pi
            out[i] = w
        return out

    def nearest_rows(self, Q: np.ndarray, references: np.ndarray) -> np.ndarray:
        """:meth:`nearest` on every row of ``Q`` (N × nq) against the same row of
        ``references`` (a new array)."""
        Q, m = Q.copy(), self.mask
        r = references[:, m]
        w = r + np.remainder(Q[:, m] - r + math.pi, 2.0 * math.pi) - math.pi
        lo, hi = self._lo[m], self._hi[m]
        w = np.where(w < lo, w + 2.0 * math.pi, np.where(w > hi, w - 2.0 * math.pi, w))
        Q[:, m] = w
        return Q

    def distance(self, a: np.ndarray, b: np.ndarray) -> float:
        """Largest joint difference ``|a − b|`` (rad, m), modulo 2π on the wrapping joints."""
        d = a - b
        d[self.mask] = np.remainder(d[self.mask] + math.pi, 2.0 * math.pi) - math.pi
        return float(np.max(np.abs(d), initial=0.0))
