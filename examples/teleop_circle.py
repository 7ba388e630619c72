"""Teleop-style scripted targets from a TOML controller: the UR5e tool follows a circle
and a figure-eight (r = 0.1 m, 0.31 m/s), each with and without feedforward velocity.

The error is lag-free: the tool at the start of a tick against that tick's target.
Writes to --out: teleop_circle.png (tracking error, four runs) and teleop_circle.mp4
(the figure-eight with feedforward; MUJOCO_GL=egl, needs the `video` extra).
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

HERE = Path(__file__).parent
RADIUS, OMEGA = 0.1, np.pi  # m, rad/s


def offset(shape: str, t: float) -> tuple[np.ndarray, np.ndarray]:
    """Target offset from the start (m) and its velocity (m/s) at time t (s)."""
    s, c = np.sin(OMEGA * t), np.cos(OMEGA * t)
    if shape == "circle":
        return RADIUS * np.array([c - 1, s, 0]), RADIUS * OMEGA * np.array([-s, c, 0])
    # figure-eight (lemniscate of Gerono): x = r sin ωt, y = r sin ωt cos ωt
    return RADIUS * np.array([s, s * c, 0]), RADIUS * OMEGA * np.array([c, c * c - s * s, 0])


def run(config: Path, shape: str, feedforward: bool, seconds: float, movie=None, watch=False):
    """One run; returns its telemetry (qpik.telemetry fields: t, error in m, ...)."""
    ctrl = qpik.load_controller(config)  # a qpik.Controller (kinematic plant)
    tool = ctrl.tasks["tool"]
    view = video.Viewer(ctrl.model, ctrl.configuration.data, enabled=watch)
    T0 = tool.target.as_matrix()  # the tool's start pose
    trail = T0[:3, 3] + np.array([offset(shape, t)[0] for t in np.linspace(0, 2, 100)])

    def move_target(c: qpik.Controller) -> None:  # before each tick, at t = c.time
        p, v = offset(shape, c.time)
        T = T0.copy()
        T[:3, 3] += p
        tool.set_target(T, velocity=np.r_[v if feedforward else np.zeros(3), 0, 0, 0])
        if movie is not None and c.ticks % round(0.04 / c.dt) == 0:  # 25 frames/s
            movie.frame(c.configuration.q, target=T[:3, 3], trail=trail)
            view.sync(T[:3, 3], pause=0.04)  # about real time

    recorder = qpik.Recorder(telemetry.frame_fields(ctrl.model, tool))
    ctrl.listeners.append(recorder)
    ctrl.run(round(seconds / ctrl.dt), before_tick=move_target)
    view.close()
    return recorder.arrays()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default=HERE / "configs" / "ur5e_pose.toml")
    parser.add_argument("--quick", action="store_true", help="1 s instead of 4 s")
    parser.add_argument("--out", type=Path, default=Path("out/teleop_circle"), help="folder")
    parser.add_argument("--viewer", action="store_true", help="watch the video's run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    seconds = 1.0 if args.quick else 4.0

    ctrl = qpik.load_controller(args.config)
    look = 0.6 * ctrl.tasks["tool"].target.translation()  # m, between base and tool
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for shape in ("circle", "figure-eight"):
        for ff in (True, False):
            shown = shape == "figure-eight" and ff
            out = args.out / "teleop_circle.mp4"
            movie = video.Video(ctrl.model, out, lookat=look, distance=1.2) if shown else None
            rec = run(args.config, shape, ff, seconds, movie, watch=shown and args.viewer)
            label = f"{shape}, {'with' if ff else 'without'} feedforward"
            after = rec["t"] >= 0.5  # past the start transient
            print(f"{label:<36} max error after 0.5 s: {rec['error'][after].max() * 1e3:7.3f} mm")
            ax.semilogy(rec["t"], rec["error"] * 1e3, ls="-" if ff else "--", label=label)
            if movie is not None and movie.close():
                print(f"wrote {movie.path} ({movie.frames} frames)")
    ax.set(xlabel="t [s]", ylabel="position error [mm]", title=Path(args.config).name)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(args.out / "teleop_circle.png", dpi=80)
    print(f"wrote {args.out / 'teleop_circle.png'}")


if __name__ == "__main__":
    main()
