"""Collision avoidance: the UR5e tool is sent straight through a sphere; with
`qpik.CollisionAvoidanceLimit` on the wrist and forearm against it, the QP steers the
tool over the sphere and keeps every pair at least 1 cm apart, then reaches the goal.

The sphere is added to the shipped scene with MuJoCo's MjSpec. Writes to --out:
collision_avoidance.png (side view of the tool path; distance to the sphere against
time) and collision_avoidance.mp4 (the avoiding run; MUJOCO_GL=egl, `video` extra).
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
import mujoco

import qpik
from qpik import video

CENTRE, RADIUS = np.array([0.49, -0.1, 0.45]), 0.06  # m, on the tool's straight path
LINKS = ["forearm", "wrist_1", "wrist_2", "wrist_3"]


def run(model: mujoco.MjModel, avoid: bool, seconds: float, movie=None, watch=False) -> dict:
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask("attachment_site", position_cost=1.0, orientation_cost=0.05, gain=5.0)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
    if avoid:  # one row per (link, sphere) pair closer than 10 cm: ḋ ≥ −γ (d − 1 cm)/dt
        pairs = [(LINKS, ["obstacle"])]  # geom names: each link against the sphere
        limits.append(qpik.CollisionAvoidanceLimit(model, pairs, 0.85, 0.01, 0.1))  # γ, m, m
    ctrl = qpik.Controller(qpik.Solver([tool], limits, damping=0.01), cfg, dt=0.002)
    T0 = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
    links, sphere = [model.geom(n).id for n in LINKS], model.geom("obstacle").id
    rec = {"t": [], "tool": [], "distance": []}
    view = video.Viewer(model, cfg.data, enabled=watch)
    for k in range(round(seconds / ctrl.dt)):
        s = min(ctrl.time / 2.0, 1.0)  # 0.45 m along −y in 2 s, smooth start and stop
        T = T0.copy()
        T[1, 3] -= 0.45 * (3 * s**2 - 2 * s**3)
        tool.set_target(T)
        if movie is not None and k % 20 == 0:
            movie.frame(cfg.q, target=T[:3, 3])
            view.sync(T[:3, 3], pause=0.04)  # about real time
        ctrl.step()
        rec["t"].append(ctrl.time)
        rec["tool"].append(
            cfg.get_transform_frame_to_world("attachment_site", "site").translation()
        )
        rec["distance"].append(min(mujoco.mj_geomDistance(model, cfg.data, g, sphere, 0.5, None)
                                   for g in links))  # m, < 0 when they penetrate  # fmt: skip
    view.close()
    return {k: np.array(v) for k, v in rec.items()} | {"goal": T[:3, 3]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1.5 s instead of 3 s")
    parser.add_argument("--out", type=Path, default=Path("out/collision_avoidance"))
    parser.add_argument("--viewer", action="store_true", help="watch the avoiding run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    spec = mujoco.MjSpec.from_file(str(qpik.scenes.path("ur5e")))
    spec.worldbody.add_geom(name="obstacle", type=mujoco.mjtGeom.mjGEOM_SPHERE,
                            size=[RADIUS, 0, 0], pos=CENTRE, rgba=[0.9, 0.3, 0.2, 1])  # fmt: skip
    model = spec.compile()
    seconds = 1.5 if args.quick else 3.0
    movie = video.Video(model, args.out / "collision_avoidance.mp4", lookat=CENTRE * 0.7,
                        distance=1.2, azimuth=20.0, elevation=-15.0)  # fmt: skip
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(10, 3.6))
    ax1.add_patch(plt.Circle((CENTRE[1], CENTRE[2]), RADIUS, color="C3", alpha=0.3))
    for avoid in (False, True):
        rec = run(model, avoid, seconds, movie if avoid else None, watch=avoid and args.viewer)
        label = "with CollisionAvoidanceLimit" if avoid else "without"
        error = np.linalg.norm(rec["tool"][-1] - rec["goal"])
        print(
            f"{label:<30} closest {rec['distance'].min() * 1e3:6.1f} mm, end {error * 1e3:.2f} mm"
        )
        ax1.plot(rec["tool"][:, 1], rec["tool"][:, 2], label=label)
        ax2.plot(rec["t"], rec["distance"] * 1e3, label=label)
    if movie.close():
        print(f"wrote {movie.path} ({movie.frames} frames)")
    ax1.set(xlabel="y [m]", ylabel="z [m]", title="tool path, side view (sphere in red)",
            aspect="equal")  # fmt: skip
    ax2.axhline(10, color="k", ls="--", lw=0.8, label="minimum distance 10 mm")
    ax2.set(xlabel="t [s]", ylabel="closest link–sphere distance [mm]")
    for ax, where in ((ax1, "lower left"), (ax2, "upper right")):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8, loc=where)
    fig.tight_layout()
    fig.savefig(args.out / "collision_avoidance.png", dpi=80)
    print(f"wrote {args.out / 'collision_avoidance.png'}")


if __name__ == "__main__":
    main()
