"""The UR5e in MuJoCo physics under qpik's joint servo: three tool paths and the sag.

For one start (the home keyframe) and one goal (0.25, -0.25, -0.2) m away, the tool
moves by

1. batch IK + joint PD with gravity compensation (``solve_ik``, then a step of the
   servo's reference to its answer): a curve, since each joint moves on its own;
2. differential IK through the same servo (the target slides along the straight line
   in 1 s, the solver's command integrated into the reference at 500 Hz, physics at
   2 kHz): the line, within a few mm;
3. batch IK + joint PD *without* gravity compensation: the curve, ending short of the
   goal by the sag.

Then the sag of the uncompensated arm at the home pose against Kp (it falls as 1/Kp).

Run: python examples/servo_paths.py [--quick] [--out DIR]
Headless; writes DIR/servo_paths.png and DIR/sag_vs_kp.png and prints the figures.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import qpik
import qpik.servo as sv

SITE = "attachment_site"
DT = 0.002  # control period (s): 500 Hz
PHYSICS_DT = 0.0005  # physics step (s): 2 kHz
OFFSET = np.array([0.25, -0.25, -0.2])  # goal - start (m)


def ur5e() -> tuple[object, qpik.Configuration]:
    model = qpik.scenes.load("ur5e")
    model.opt.timestep = PHYSICS_DT
    return model, qpik.Configuration.from_keyframe(model, "home")


def line_deviation(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Largest distance (m) of the points ``x`` (N×3) from the segment a–b."""
    u = (b - a) / np.linalg.norm(b - a)
    s = np.clip((x - a) @ u, 0.0, np.linalg.norm(b - a))
    return float(np.linalg.norm(x - a - np.outer(s, u), axis=1).max())


def batch_ik_then_pd(T_goal: np.ndarray, ticks: int, compensate: bool) -> np.ndarray:
    """Tool positions (m) of batch IK + joint PD, one per control tick."""
    model, cfg = ur5e()
    q_goal = qpik.solve_ik(model, SITE, T_goal, q0=cfg.q).q
    plant = sv.PhysicsPlant(sv.JointServo(model, gravity_compensation=compensate))
    return sv.run_position(plant, cfg, q_goal, ticks, DT, site=SITE)["x"]


def differential_ik(T_start: np.ndarray, b: np.ndarray, ticks: int) -> np.ndarray:
    """Tool positions (m) of differential IK through the servo, the target moving along
    the line a–b with a smoothstep profile over 1 s (velocity fed forward)."""
    model, cfg = ur5e()
    a = T_start[:3, 3]
    task = qpik.FrameTask(SITE, gain=10.0, model=model)  # 1/s
    solver = qpik.Solver([task], [qpik.VelocityLimit(model)], damping=0.01)
    ctrl = qpik.Controller(solver, cfg, DT, plant=sv.PhysicsPlant(sv.JointServo(model)))

    def along_the_line(c: qpik.Controller) -> None:
        s = min(c.time, 1.0)  # the move lasts 1 s
        T = T_start.copy()
        T[:3, 3] = a + (3 * s**2 - 2 * s**3) * (b - a)
        task.set_target(T, velocity=np.r_[(6 * s - 6 * s**2) * (b - a), 0.0, 0.0, 0.0])

    return sv.run_velocity(ctrl, ticks, along_the_line, site=SITE)["x"]


def sag_against_kp(scales: np.ndarray) -> np.ndarray:
    """Steady-state sag max |q_d − q| (rad) at the home pose without compensation, for
    Kp = scale × the default gains (Kd critical)."""
    model, cfg = ur5e()
    q_d, (kp0, _) = cfg.q.copy(), sv.default_gains(model)
    sags = []
    for scale in scales:
        cfg.update(q_d)
        servo = sv.JointServo(model, kp=scale * kp0, gravity_compensation=False)
        out = sv.run_position(sv.PhysicsPlant(servo), cfg, q_d, round(1.5 / DT), DT)
        sags.append(np.abs(q_d - out["q"][-1]).max())
    return np.array(sags)


def plot_paths(paths: dict[str, np.ndarray], a: np.ndarray, b: np.ndarray, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
    for ax, (i, j) in zip(axes, ((0, 1), (0, 2))):
        ax.plot([a[i], b[i]], [a[j], b[j]], "k--", lw=1, label="straight line")
        for label, x in paths.items():
            ax.plot(x[:, i], x[:, j], label=label)
        ax.plot(*b[[i, j]], "k*", ms=10)
        ax.set_xlabel(f"{'xyz'[i]} [m]")
        ax.set_ylabel(f"{'xyz'[j]} [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    axes[0].set_title("tool path, top view")
    axes[1].set_title("tool path, side view")
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def plot_sag(kp: np.ndarray, sags: np.ndarray, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    fig, ax = plt.subplots(figsize=(5, 4))
    ax.loglog(kp, sags * 1e3, "o-", label="measured (MuJoCo)")
    ax.loglog(kp, sags[0] * 1e3 * kp[0] / kp, "k--", lw=1, label="∝ 1/Kp")
    ax.set_xlabel("shoulder-lift Kp [N·m/rad]")
    ax.set_ylabel("sag without g(q), max |q_d − q| [mrad]")
    ax.set_title("UR5e at home, no gravity compensation")
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.grid(alpha=0.3, which="both")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer gains")
    parser.add_argument("--out", type=Path, default=Path("servo_paths_out"), help="folder")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    ticks = 750 if args.quick else 1500  # 1.5 s or 3 s

    _, cfg = ur5e()
    T_start = cfg.get_transform_frame_to_world(SITE, "site").as_matrix()
    a = T_start[:3, 3].copy()
    b = a + OFFSET
    T_goal = T_start.copy()
    T_goal[:3, 3] = b
    paths = {
        "batch IK + PD": batch_ik_then_pd(T_goal, ticks, compensate=True),
        "differential IK + servo": differential_ik(T_start, b, ticks),
        "batch IK + PD, no g(q)": batch_ik_then_pd(T_goal, ticks, compensate=False),
    }
    for label, x in paths.items():
        print(
            f"{label:>26}: {line_deviation(x, a, b) * 1e3:6.1f} mm from the line, "
            f"ends {np.linalg.norm(x[-1] - b) * 1e3:6.2f} mm from the goal"
        )
    plot_paths(paths, a, b, args.out / "servo_paths.png")

    scales = np.array([1.0, 2.0, 4.0]) if args.quick else np.geomspace(0.5, 8.0, 5)
    sags = sag_against_kp(scales)
    kp = scales * sv.default_gains(ur5e()[0])[0][1]  # the shoulder-lift joint's
    for k, s in zip(kp, sags):
        print(f"Kp(shoulder lift) = {k:7.1f} N·m/rad: sag {s * 1e3:6.2f} mrad")
    plot_sag(kp, sags, args.out / "sag_vs_kp.png")
    print(f"wrote {args.out / 'servo_paths.png'} and {args.out / 'sag_vs_kp.png'}")


if __name__ == "__main__":
    main()
