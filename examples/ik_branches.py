"""Batch IK: every solution branch of one UR5e tool pose, drawn side by side.

`qpik.solve_ik_all` runs `qpik.solve_ik` from many seeded starts and keeps the distinct
answers (shoulder left/right × elbow up/down × wrist flip: up to 8 for a 6-joint arm
like the UR5e). Each branch reaches the same pose; MuJoCo's contacts then tell which
ones put the arm through the floor. Writes ik_branches.png (offscreen renders,
MUJOCO_GL=egl; the joint angles instead when rendering is unavailable) to --out.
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="32 seeded starts, not 64")
    parser.add_argument("--out", type=Path, default=Path("out/ik_branches"), help="folder")
    parser.add_argument("--viewer", action="store_true", help="show each branch for 2 s")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)

    model = qpik.scenes.load("ur5e")
    T_world_target = np.eye(4)  # 0.4 m ahead, 0.2 m left, 0.3 m up; tool pointing down
    T_world_target[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T_world_target[:3, 3] = [0.4, 0.2, 0.3]
    branches = qpik.solve_ik_all(
        model, "attachment_site", T_world_target, attempts=32 if args.quick else 64
    )
    data = mujoco.MjData(model)
    titles = []
    for k, r in enumerate(branches):
        data.qpos[:] = r.q
        mujoco.mj_forward(model, data)  # contacts at this configuration
        hits = sorted({f"{model.geom(c.geom1).name}–{model.geom(c.geom2).name}"
                       for c in data.contact[: data.ncon] if c.dist < 0})  # fmt: skip
        where = f"{len(hits)} pairs penetrate ({hits[0]}, …)" if hits else "collision-free"
        titles.append(f"branch {k + 1}: {r.position_error * 1e3:.2f} mm, {where}")
        print(f"{titles[-1]:<60} q = {np.round(r.q, 2)} rad")

    with video.Viewer(model, data, enabled=args.viewer) as view:
        for r in branches:
            data.qpos[:] = r.q
            mujoco.mj_forward(model, data)
            view.sync(T_world_target[:3, 3], pause=2.0)
    images = video.snapshots(
        model, [r.q for r in branches], target=T_world_target[:3, 3], lookat=[0.15, 0.1, 0.2],
        distance=1.35, azimuth=120.0, elevation=-15.0,
    )  # fmt: skip
    cols = min(4, len(branches))
    rows = -(-len(branches) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.2 * cols, 2.9 * rows), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for k, (ax, r) in enumerate(zip(axes.flat, branches)):
        if images is not None:
            ax.imshow(images[k])
        else:
            ax.text(0.5, 0.5, "\n".join(f"q{i + 1} = {v:+.2f} rad" for i, v in enumerate(r.q)),
                    ha="center", va="center", family="monospace")  # fmt: skip
        ax.set_title(titles[k].replace(": ", "\n", 1), fontsize=8)
    fig.suptitle(f"UR5e: {len(branches)} IK branches of one tool pose", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out / "ik_branches.png", dpi=70)
    print(f"wrote {args.out / 'ik_branches.png'}")


if __name__ == "__main__":
    main()
