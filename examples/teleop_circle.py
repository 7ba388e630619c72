"""Teleop-style scripted target: the UR5e tool follows a circle, from a TOML controller.

Run: python examples/teleop_circle.py [examples/configs/ur5e_pose.toml]
Writes teleop_circle.png (tracking error over time) and prints a summary.
Headless; --render also saves a rendered frame (MUJOCO_GL=egl, software Mesa).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")  # headless rendering; before mujoco is imported

import qpik

HERE = Path(__file__).parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default=HERE / "configs" / "ur5e_pose.toml")
    parser.add_argument("--duration", type=float, default=4.0, help="s")
    parser.add_argument("--render", action="store_true", help="save a frame (MUJOCO_GL=egl)")
    args = parser.parse_args()

    ctrl = qpik.load_controller(args.config)  # a qpik.Controller (kinematic plant)
    tool = ctrl.tasks["tool"]
    T0 = tool.target.as_matrix()  # starts at the tool's pose
    radius, omega = 0.1, np.pi  # m, rad/s (0.31 m/s)
    center = T0[:3, 3] - [radius, 0.0, 0.0]
    site = ctrl.model.site(tool.frame_name).id

    def follow_circle(c: qpik.Controller) -> None:  # before each tick, at t = c.time
        t = c.time
        T = T0.copy()
        T[:3, 3] = center + radius * np.array([np.cos(omega * t), np.sin(omega * t), 0.0])
        v = radius * omega * np.array([-np.sin(omega * t), np.cos(omega * t), 0.0])
        tool.set_target(T, velocity=np.r_[v, 0.0, 0.0, 0.0])  # feedforward (m/s, rad/s)

    def error(tick: qpik.Tick) -> float:  # m, after the tick, to the tick's target
        return np.linalg.norm(tool.target.translation() - tick.configuration.data.site_xpos[site])

    recorder = qpik.Recorder({"error": error})
    ctrl.listeners.append(recorder)
    n = round(args.duration / ctrl.dt)
    sol = ctrl.run(n, before_tick=follow_circle)
    errors = recorder.arrays()["error"]
    print(f"{args.config}: backend {ctrl.solver.backend}, {n} ticks of {ctrl.dt * 1e3:.1f} ms")
    print(
        f"tracking error after 1 s: max {errors[round(1 / ctrl.dt) :].max() * 1e3:.3f} mm, "
        f"last status {str(sol.status)!r}"
    )

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3))
    ax.semilogy(np.arange(n) * ctrl.dt, np.maximum(errors, 1e-9))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("position error [m]")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig("teleop_circle.png", dpi=100)
    plt.close(fig)
    print("wrote teleop_circle.png")

    if args.render:
        import mujoco

        renderer = mujoco.Renderer(ctrl.model, 480, 640)
        try:
            ctrl.configuration.data.mocap_pos[0] = tool.target.translation()  # target
            mujoco.mj_forward(ctrl.model, ctrl.configuration.data)
            renderer.update_scene(ctrl.configuration.data)
            plt.imsave("teleop_circle_frame.png", renderer.render())
        finally:
            renderer.close()
        print("wrote teleop_circle_frame.png")


if __name__ == "__main__":
    main()
