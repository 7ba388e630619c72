"""Redundancy: the 7-joint Panda tracks a tool circle while a posture task holds its
joints near `home` in the null space of the tool task. Posture cost 0 lets the joints
drift (the same tool pose, other joints, after each circle); a small cost holds them at
little cost to the tool; a large one pulls the tool off its path; strict priority
(`Solver(primary=[tool])`) holds them at none.

Writes redundancy.png (tool error; joints' distance from home after each circle) to --out.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import qpik
from qpik import telemetry, video

RADIUS, OMEGA = 0.15, 2.0  # m, rad/s: 0.3 m/s in the y-z plane


def run(posture_cost: float, strict: bool, seconds: float, watch: bool = False) -> dict:
    model = qpik.scenes.load("panda")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    q_home = cfg.q
    tool = qpik.FrameTask("tcp", position_cost=1.0, orientation_cost=0.5, gain=10.0)
    posture = qpik.PostureTask(model, cost=posture_cost, gain=2.0)  # cost 1/rad, gain 1/s
    posture.set_target(q_home)
    limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]
    if strict:  # two QPs: the posture only in what the tool task leaves
        solver = qpik.Solver([posture], limits, primary=[tool], damping=0.01)
    else:  # one weighted QP
        solver = qpik.Solver([tool, posture], limits, damping=0.01)
    ctrl = qpik.Controller(solver, cfg, dt=0.002)
    T0 = cfg.get_transform_frame_to_world("tcp", "site").as_matrix()
    view = video.Viewer(model, cfg.data, enabled=watch)

    def circle(c: qpik.Controller) -> None:
        s, co = np.sin(OMEGA * c.time), np.cos(OMEGA * c.time)
        T = T0.copy()
        T[:3, 3] += RADIUS * np.array([0, s, co - 1])
        tool.set_target(T, velocity=RADIUS * OMEGA * np.array([0, co, -s, 0, 0, 0]))
        if c.ticks % 10 == 0:
            view.sync(T[:3, 3], pause=10 * c.dt)  # about real time

    fields = telemetry.frame_fields(model, tool)
    fields["posture_distance"] = lambda tick: np.linalg.norm(tick.q - q_home)  # rad
    recorder = qpik.Recorder(fields)
    ctrl.listeners.append(recorder)
    ctrl.run(round(seconds / ctrl.dt), before_tick=circle)
    view.close()
    return recorder.arrays()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="1 circle instead of 4")
    parser.add_argument("--out", type=Path, default=Path("out/redundancy"), help="folder")
    parser.add_argument("--viewer", action="store_true", help="watch the strict-priority run")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    period = 2 * np.pi / OMEGA  # s, one circle
    cycles = 1 if args.quick else 4

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(9, 3.5))
    print(f"{'posture':<22}{'max tool error mm':>18}{'‖q − q_home‖ after each circle, rad':>40}")
    for cost, strict in ((0.0, False), (0.01, False), (0.1, False), (1.0, False), (1.0, True)):
        label = f"cost {cost:g}" + (", strict priority" if strict else "")
        rec = run(cost, strict, cycles * period + 0.01, watch=strict and args.viewer)
        after = rec["t"] >= 0.5  # past the start transient
        ends = [np.argmin(np.abs(rec["t"] - k * period)) for k in range(cycles + 1)]
        home = rec["posture_distance"][ends]  # same point of the circle: only drift differs
        print(f"{label:<22}{rec['error'][after].max() * 1e3:>18.3f}    {np.round(home[1:], 4)}")
        ls = "--" if strict else "-"
        ax1.semilogy(rec["t"], rec["error"] * 1e3, ls=ls, lw=0.9, label=label)
        ax2.plot(range(cycles + 1), home, "o" + ls, label=label)
    ax1.set(xlabel="t [s]", ylabel="tool position error [mm]", title="tool circle (0.3 m/s)")
    ax2.set(xlabel="circles completed", ylabel="‖q − q_home‖ [rad]", title="null-space drift")
    for ax in (ax1, ax2):
        ax.grid(alpha=0.3)
    ax2.legend(fontsize=7)
    fig.suptitle("Panda: tool task + posture task", fontsize=10)
    fig.tight_layout()
    fig.savefig(args.out / "redundancy.png", dpi=80)
    print(f"wrote {args.out / 'redundancy.png'}")


if __name__ == "__main__":
    main()
