"""Pseudoinverse vs damped least squares at the workspace edge — the 5-minute version of
`qpik compare`, with the public API only.

The UR5e tool heads for a target 5 cm outside its reach. The undamped pseudoinverse
(λ = 0) hits the joint speed limit as σ_min → 0 and chatters there; DLS (λ = 0.05) and
the QP with the same λ settle 50 mm short, at the workspace boundary, without ever
saturating. Writes singularity.png (error, joint speeds against their limit, σ_min).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import qpik
from qpik import video

CONTROLLERS = {  # name: (λ, how the joint speed limit meets the command)
    "pinv-clip": (0.0, "clip"),
    "pinv-scale": (0.0, "scale"),
    "dls-clip": (0.05, "clip"),
    "qp": (0.05, "qp"),
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1.5 s instead of 3 s")
    parser.add_argument("--out", type=Path, default=Path("out/singularity"), help="folder")
    parser.add_argument("--viewer", action="store_true", help="watch the pinv-clip run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    model = qpik.scenes.load("ur5e")
    home = qpik.Configuration.from_keyframe(model, "home")
    x0 = home.get_transform_frame_to_world("attachment_site", "site").translation()
    shoulder = home.data.xanchor[model.joint(qpik.scenes.facts("ur5e").shoulder_joint).id]
    d = (x0 - shoulder) / np.linalg.norm(x0 - shoulder)  # straight out from the shoulder
    _, edge = qpik.workspace.support_point(model, "attachment_site", d, home.q)  # farthest, m
    T_target = np.eye(4)
    T_target[:3, 3] = edge + 0.05 * d  # 5 cm outside the workspace
    vmax = qpik.scenes.velocity_limits(model)  # rad/s

    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    print(f"{'controller':<12}{'at limit %':>11}{'final error mm':>16}{'min σ_min':>11}")
    for name, (damping, mode) in CONTROLLERS.items():
        cfg = qpik.Configuration(model, home.q)
        task = qpik.FrameTask("attachment_site", orientation_cost=0.0, gain=2.0)  # 1/s
        task.set_target(T_target)
        limits = [qpik.VelocityLimit(model), qpik.ConfigurationLimit(model)]
        ctrl = qpik.Controller(qpik.Solver([task], limits, damping=damping, limit_mode=mode),
                               cfg, dt=0.002)  # fmt: skip
        t, err, qdot, sigma = [], [], [], []
        view = video.Viewer(model, cfg.data, enabled=args.viewer and name == "pinv-clip")
        for k in range(round((1.5 if args.quick else 3.0) / ctrl.dt)):
            if k % 10 == 0:
                view.sync(T_target[:3, 3], pause=10 * ctrl.dt)  # about real time
            t.append(ctrl.time)
            err.append(np.linalg.norm(task.compute_error(cfg)[:3]))
            sol = ctrl.step()
            qdot.append(sol.qdot / vmax)  # each joint against its own limit
            sigma.append(sol.sigma_min)  # of the position Jacobian, m/rad
        view.close()
        qdot = np.array(qdot)
        worst = np.argmax(np.abs(qdot).max(axis=0))
        at_limit = 100 * np.mean(np.abs(qdot).max(axis=1) >= 1 - 1e-9)
        print(f"{name:<12}{at_limit:>11.1f}{err[-1] * 1e3:>16.2f}{min(sigma):>11.1e}")
        ls = "--" if name == "qp" else "-"  # the QP equals DLS here: no limit binds
        axes[0].plot(t, np.array(err) * 1e3, ls=ls, label=name)
        axes[1].plot(t, qdot[:, worst], ls=ls, lw=0.8, label=f"{name}: joint {worst + 1}")
        axes[2].semilogy(t, sigma, ls=ls, label=name)
    axes[0].set(xlabel="t [s]", ylabel="distance to target [mm]", title="error (50 mm = edge)")
    axes[1].set(xlabel="t [s]", ylabel="qdot_i / limit_i", title="fastest joint (±1 = limit)")
    axes[2].axhline(0.05, color="k", ls=":", lw=0.8)
    axes[2].text(0, 0.055, "λ = 0.05", fontsize=8)
    axes[2].set(xlabel="t [s]", ylabel="σ_min(J_p) [m/rad]", title="distance to singularity")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out / "singularity.png", dpi=80)
    print(f"wrote {args.out / 'singularity.png'}")


if __name__ == "__main__":
    main()
