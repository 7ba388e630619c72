"""Reachable-workspace geometry of a frame's position, computed numerically.

The reachable workspace W = {f(q) : q within the joint ranges} of a site's position
f(q) is described by its support function h(d) = max_{x in W} dᵀx: the hyperplane
dᵀx = h(d) touches W at the support point p*, and the point p* + δd is exactly δ from
W (all of W lies in dᵀx ≤ h(d), and p* is in W). :func:`support_point` finds p* by
local ascent, so this holds when the ascent starts in the basin of the global maximum.
"""

from __future__ import annotations

import mujoco
import numpy as np

from .configuration import SCALAR_JOINTS, frame_id
from .exceptions import InvalidValueError


def support_point(
    model: mujoco.MjModel,
    site: str,
    direction: np.ndarray,
    q0: np.ndarray,
    iterations: int = 20000,
    tol: float = 1e-12,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Maximise :math:`d^T f(q)` over the joint ranges: the workspace's support point.

    Every reachable point :math:`x` satisfies :math:`d^T x \le d^T f(q^\star)`, so the
    hyperplane through :math:`p^\star = f(q^\star)` with normal :math:`d` supports the
    workspace and the point :math:`p^\star + \delta d` lies exactly δ outside it (its
    unique nearest reachable point is :math:`p^\star`). Projected gradient ascent with
    Armijo backtracking from ``q0`` (a local maximum; start near the arm's stretch).

    Args:
        model: Model with hinge/slide joints only.
        site: Site whose position f(q) is maximised.
        direction: d, any nonzero 3-vector (normalised here).
        q0: Start configuration (rad).

    Returns:
        ``(q_star, p_star)``: the maximiser (rad, m) and f(q_star) in the world frame (m).

    Raises:
        InvalidValueError: ``direction`` is zero or not finite, or the model has a
            free or ball joint.
        InvalidFrameError: no site ``site``.
    """
    d = np.asarray(direction, dtype=float)
    norm = np.linalg.norm(d)
    if not np.isfinite(norm) or norm == 0:
        raise InvalidValueError(f"direction must be a finite nonzero 3-vector, got {direction}")
    d = d / norm
    _check_scalar_joints(model)
    sid = frame_id(model, site, "site")
    data = mujoco.MjData(model)
    lo = np.where(model.jnt_limited, model.jnt_range[:, 0], -np.inf)
    hi = np.where(model.jnt_limited, model.jnt_range[:, 1], np.inf)
    jacp = np.zeros((3, model.nv))

    def value(q: np.ndarray) -> float:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        return float(d @ data.site_xpos[sid])

    def gradient(q: np.ndarray) -> np.ndarray:
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        mujoco.mj_jacSite(model, data, jacp, None, sid)
        return jacp.T @ d

    q = np.clip(np.array(q0, dtype=float), lo, hi)
    f = value(q)
    step = 1.0
    for _ in range(iterations):
        g = gradient(q)
        while True:
            q_new = np.clip(q + step * g, lo, hi)
            f_new = value(q_new)
            if f_new >= f + 1e-4 * g @ (q_new - q) or step < 1e-12:
                break
            step *= 0.5
        moved = np.abs(q_new - q).max()
        q, gain, f = q_new, f_new - f, f_new
        step = min(step * 2.0, 10.0)
        if moved < tol or (gain >= 0 and gain < 1e-16 and moved < 1e-9):
            break
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    return q, data.site_xpos[sid].copy()


def _check_scalar_joints(model: mujoco.MjModel) -> None:
    types = [int(t) for t in model.jnt_type]
    others = [model.joint(j).name for j, t in enumerate(types) if t not in SCALAR_JOINTS]
    if others:
        raise InvalidValueError(
            f"support_point needs a model with hinge/slide joints only; free/ball joints: {others}"
        )
