"""Teleop-style waypoints: the UR5e tool through a scripted sequence of poses as an
operator would command them — minimum-jerk moves with feedforward, a pause, then a
sudden 0.2 m jump that drives joints onto their speed limits (the QP holds them there).

Writes to --out: teleop_waypoints.png (error; joint speeds against their limits) and
teleop_waypoints.mp4; --save FILE.npz keeps the telemetry, --load FILE.npz replots it.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

if sys.platform == "linux" and not os.environ.get("DISPLAY"):  # headless: offscreen EGL
    os.environ.setdefault("MUJOCO_GL", "egl")  # (read when mujoco is imported)
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt

import qpik
from qpik import telemetry, video

# (arrival time s, offset from the start m, yaw about world z rad); a repeated pose = pause
WAYPOINTS = [(0.0, [0, 0, 0], 0.0), (1.0, [0, 0.15, 0], 0.0), (2.0, [-0.1, 0.15, 0.1], 0.5),
             (3.0, [-0.1, 0.15, 0.1], 0.5), (3.0, [0.1, 0.15, 0.1], 0.5),  # pause, then jump
             (4.0, [0.1, 0.15, 0.1], 0.5), (5.0, [0, 0, 0], 0.0)]  # fmt: skip


def command(t: float, T0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The operator's pose (4×4) and its twist (m/s, rad/s; world) at time t (s)."""
    i = max(k for k, w in enumerate(WAYPOINTS) if w[0] <= t or k == 0)
    (t0, p0, a0), (t1, p1, a1) = WAYPOINTS[i], WAYPOINTS[min(i + 1, len(WAYPOINTS) - 1)]
    tau = np.clip((t - t0) / (t1 - t0), 0, 1) if t1 > t0 else 1.0
    s, ds = 10 * tau**3 - 15 * tau**4 + 6 * tau**5, 30 * tau**2 * (1 - tau) ** 2  # min-jerk
    ds = ds / (t1 - t0) if t1 > t0 else 0.0
    yaw = a0 + s * (a1 - a0)
    c, n = np.cos(yaw), np.sin(yaw)
    T = T0.copy()
    T[:3, :3] = np.array([[c, -n, 0], [n, c, 0], [0, 0, 1]]) @ T0[:3, :3]
    T[:3, 3] += np.add(p0, s * np.subtract(p1, p0))
    return T, np.r_[ds * np.subtract(p1, p0), 0, 0, ds * (a1 - a0)]


def simulate(out: Path, seconds: float, watch: bool) -> dict:
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask("attachment_site", position_cost=1.0, orientation_cost=0.5, gain=10.0)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]  # π rad/s each
    ctrl = qpik.Controller(qpik.Solver([tool], limits, damping=0.01), cfg, dt=0.002)
    T0 = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    movie = video.Video(model, out / "teleop_waypoints.mp4", lookat=0.5 * T0[:3, 3], distance=1.4)
    view = video.Viewer(model, cfg.data, enabled=watch)
    ctrl.listeners.append(recorder := qpik.Recorder(telemetry.frame_fields(model, tool)))

    def operator(c: qpik.Controller) -> None:  # before each tick, at t = c.time
        T, twist = command(c.time, T0)
        tool.set_target(T, velocity=twist)
        if c.ticks % 20 == 0:  # 25 frames/s
            movie.frame(c.configuration.q, target=T[:3, 3])
            view.sync(T[:3, 3], pause=0.04)

    ctrl.run(round(seconds / ctrl.dt), before_tick=operator)
    view.close()
    if movie.close():
        print(f"wrote {movie.path} ({movie.frames} frames)")
    return dict(recorder.arrays(), speed_limits=qpik.scenes.velocity_limits(model))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="the first 3.5 s only")
    parser.add_argument("--out", type=Path, default=Path("out/teleop_waypoints"))
    parser.add_argument("--viewer", action="store_true", help="watch in MuJoCo's viewer")
    parser.add_argument("--save", type=Path, help="store the telemetry (.npz)")
    parser.add_argument("--load", type=Path, help="plot a stored run instead of running")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    seconds = 3.5 if args.quick else 6.0
    run = (
        telemetry.load(args.load).arrays if args.load else simulate(args.out, seconds, args.viewer)
    )
    if args.save:
        print(f"wrote {telemetry.save(args.save, run, scene='ur5e', dt=0.002)}")
    t, error = run["t"], run["error"]
    at_limit = np.abs(run["qdot"]) >= run["speed_limits"] - 1e-9
    back = t[(t >= 3.0) & (error < 1e-3)] - 3.0  # after the jump, within 1 mm
    settle = f"{back[0]:.2f} s" if back.size else "more than the run"
    print(f"max error {error[t < 3].max() * 1e3:.2f} mm on the smooth moves; after the "
          f"{error.max() * 1e3:.0f} mm jump, within 1 mm in {settle}; ticks with a joint at "
          f"its speed limit: {int(at_limit.any(axis=1).sum())}")  # fmt: skip
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    ax1.semilogy(t, error * 1e3)
    ax1.set(ylabel="position error [mm]", title="UR5e tool through waypoints")
    ax2.plot(t, run["qdot"], lw=0.9)
    limits = np.unique(run["speed_limits"])
    ax2.hlines([*limits, *-limits], t[0], t[-1], colors="k", linestyles="--", lw=0.8)
    ax2.set(xlabel="t [s]", ylabel="joint speed [rad/s] (--- limits)")
    for ax in (ax1, ax2):
        ax.axvspan(2.0, 3.0, color="0.9", label="pause")
        ax.axvline(3.0, color="C3", lw=0.8, label="jump")
        ax.grid(alpha=0.3)
    ax1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "teleop_waypoints.png", dpi=80)
    print(f"wrote {args.out / 'teleop_waypoints.png'}")


if __name__ == "__main__":
    main()
