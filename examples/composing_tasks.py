"""Composing tasks: the Panda's tool point (tcp, position only) moves 0.25 m sideways
and back while an orientation-only task on another frame (the hand body) keeps the gripper
pointing down and a mink ComTask (through `qpik.MinkTask`) keeps the arm's centre of
mass above its start, each with its own weight; damping and joint range, speed and
acceleration limits as usual. The tool alone, then all three with a light and a heavy
CoM weight: the hand stays level at no cost to the tool, and the weights decide how
far the tool gives way to the CoM task (moving sideways swings the whole arm).

Writes composing_tasks.png (each task's error against time) to --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import mink
import numpy as np

import qpik
from qpik import video


def run(com_cost: float | None, seconds: float, watch: bool = False) -> dict[str, np.ndarray]:
    """com_cost None: the tool task alone; else tool + hand + CoM (1/m)."""
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    tool = qpik.FrameTask("tcp", position_cost=1.0, orientation_cost=0.0, gain=5.0, name="tool")
    hand = qpik.FrameTask(
        "hand", "body", position_cost=0.0, orientation_cost=0.3, gain=5.0, name="hand"
    )
    hand.set_target_from_configuration(cfg)  # weights: 1 /m for the tool, 0.3 /rad here
    com = mink.ComTask(cost=[com_cost or 0.0, com_cost or 0.0, 0.0])  # x-y of the CoM, 1/m
    com.set_target_from_configuration(cfg)
    tasks = [tool] if com_cost is None else [tool, hand, qpik.MinkTask(com, gain=5.0, name="com")]
    limits = [
        qpik.ConfigurationLimit(model),
        qpik.VelocityLimit(model),  # the scene's rad/s
        qpik.AccelerationLimit(model, 20.0),  # rad/s²
    ]
    ctrl = qpik.Controller(qpik.Solver(tasks, limits, damping=0.02), cfg, dt=0.002)
    T0 = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
    R0 = cfg.get_transform_frame_to_world("hand", "body").rotation().as_matrix()

    def reach(c: qpik.Controller) -> None:  # 0.25 m sideways (y) and back, 1 s each way
        T = T0.copy()
        T[:3, 3] += [0, 0.125 * (1 - np.cos(np.pi * c.time)), 0]
        tool.set_target(T, velocity=[0, 0.125 * np.pi * np.sin(np.pi * c.time), 0, 0, 0, 0])

    rows = {"tool error [mm]": [], "hand tilt [deg]": [], "CoM x-y shift [mm]": []}
    view = video.Viewer(model, cfg.data, enabled=watch)
    for k in range(round(seconds / ctrl.dt)):
        reach(ctrl)
        if k % 10 == 0:
            view.sync(tool.target.translation(), pause=10 * ctrl.dt)  # about real time
        R = cfg.get_transform_frame_to_world("hand", "body").rotation().as_matrix()
        tool_error = np.linalg.norm(tool.compute_error(cfg)[:3])
        rows["tool error [mm]"].append(1e3 * tool_error)
        rows["hand tilt [deg]"].append(np.degrees(np.arccos(np.clip(R[:, 2] @ R0[:, 2], -1, 1))))
        rows["CoM x-y shift [mm]"].append(1e3 * np.linalg.norm(com.compute_error(cfg)[:2]))
        sol = ctrl.step()
    view.close()
    print(f"{_label(com_cost)}: last tick {sol.status}, residuals "
          + ", ".join(f"{k} {v:.1e}" for k, v in sol.task_residuals().items()))  # fmt: skip
    return {k: np.array(v) for k, v in rows.items()}


def _label(com_cost: float | None) -> str:
    return "tool only" if com_cost is None else f"tool + hand 0.3 + CoM {com_cost:g}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1 s instead of 2 s")
    parser.add_argument("--out", type=Path, default=Path("out/composing_tasks"))
    parser.add_argument("--viewer", action="store_true", help="watch the light-CoM run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    seconds = 1.0 if args.quick else 2.0
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    for com_cost in (None, 0.1, 2.0):
        rec = run(com_cost, seconds, watch=args.viewer and com_cost == 0.1)
        t = np.arange(len(rec["tool error [mm]"])) * 0.002
        for ax, (name, values) in zip(axes, rec.items()):
            ax.plot(t, values, ls="--" if com_cost is None else "-", label=_label(com_cost))
            ax.set(xlabel="t [s]", ylabel=name)
            print(f"  max {name:<20} {values.max():8.3f}")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle("Panda: three tasks with their own weights", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out / "composing_tasks.png", dpi=80)
    print(f"wrote {args.out / 'composing_tasks.png'}")


if __name__ == "__main__":
    main()
