"""``qpik compare`` on the command line: its options and the run that prints the table
and writes data and plots (the experiment itself is :mod:`qpik.experiments.compare`)."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import cast

import numpy as np

from ..terminal import number, ticks_for
from .compare import CONTROLLERS, DESCRIPTIONS, Scenario, format_table, run, save


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default="ur5e", help="scene name (qpik.scenes.names())")
    p.add_argument("--frame", default=None, help="end-effector site (default per scene)")
    p.add_argument("--start", default=None, help="start keyframe (default: the scene's home)")
    p.add_argument(
        "--target",
        type=number(unit="m"),
        nargs=3,
        default=None,
        metavar=("X", "Y", "Z"),
        help="target in the world frame, m (default: 5 cm outside the workspace)",
    )
    p.add_argument(
        "--margin",
        type=number(unit="m"),
        default=0.05,
        help="distance of the default target outside the workspace, m",
    )
    positive = number(0, strict=True)
    p.add_argument("--kp", type=positive, default=2.0, help="Cartesian gain, 1/s")
    p.add_argument(
        "--vmax",
        type=number(0, strict=True, unit="rad/s"),
        default=None,
        help="joint speed limit for every joint, rad/s (default: the scene's)",
    )
    p.add_argument("--damping", type=number(0), default=0.05, help="λ of the damped controllers")
    p.add_argument(
        "--w0",
        type=number(0, strict=True),
        default=None,
        help="manipulability threshold of dls-adaptive (default: 1/4 of start's)",
    )
    p.add_argument("--dt", type=positive, default=0.002, help="control period, s")
    p.add_argument("--duration", type=positive, default=3.0, help="s")
    p.add_argument("--backend", default="daqp", help="QP backend of the 'qp' controller")
    p.add_argument(
        "--controllers",
        nargs="+",
        default=list(CONTROLLERS),
        choices=CONTROLLERS,
        metavar="NAME",
        help=f"subset of {', '.join(CONTROLLERS)}",
    )
    p.add_argument(
        "--dynamics",
        action="store_true",
        help="run the controllers through the joint servo in MuJoCo physics",
    )
    p.add_argument(
        "--physics-dt", type=positive, default=0.0005, help="physics step with --dynamics, s"
    )
    p.add_argument("--out", default="qpik-compare", help="output directory")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG plots")


def main(args: argparse.Namespace) -> int:
    ticks_for(args.duration, args.dt)  # at least one tick, before anything is printed
    sc = Scenario(
        scene=args.scene,
        frame=args.frame,
        start=args.start,
        target=None if args.target is None else np.array(args.target),
        margin=args.margin,
        kp=args.kp,
        vmax=args.vmax,
        damping=args.damping,
        w0=args.w0,
        dt=args.dt,
        duration=args.duration,
        backend=args.backend,
        dynamics=args.dynamics,
        physics_dt=args.physics_dt,
    ).prepare()
    out = Path(args.out)
    print(
        f"qpik compare: {sc.scene} '{sc.frame}', start '{sc.start}' at "
        f"{np.round(sc.x_start, 4)} m, target {np.round(cast('np.ndarray', sc.target), 4)} m"
    )
    if sc.support is not None:
        print(
            f"  target is {sc.margin:.3f} m outside the workspace (support point "
            f"{np.round(sc.support, 4)} m)"
        )
    print(
        f"  K = {sc.kp} 1/s, λ = {sc.damping}, w0 = {sc.w0:.3g}, joint speed limits "
        f"{np.round(sc.speed_limits, 3)} rad/s, dt = {sc.dt} s, {sc.duration} s"
    )
    results = run(sc, args.controllers)
    table = save(results, sc, out)
    print(format_table(table))
    if sc.dynamics:
        print(f"  through the joint servo, physics at {sc.physics_dt} s:")
        for name, m in table.items():
            print(
                f"  {name:<13} motors saturated on {100 * m['torque_saturated_fraction']:.1f}% "
                f"of ticks, tracking |q_d - q| <= {m['max_tracking_error_rad']:.2e} rad"
            )
    for name in results:
        print(f"  {name:<13} {DESCRIPTIONS[name]}")
    if not args.no_plots:
        os.environ.setdefault("MPLBACKEND", "Agg")
        from .plots import plot

        files = plot(results, sc, out)
        print("plots: " + ", ".join(str(f) for f in files))
    print(f"data: {out}/<controller>.npz, {out}/metrics.json")
    return 0
