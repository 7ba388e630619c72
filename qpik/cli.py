"""The ``qpik`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from . import __version__


def _demo(args: argparse.Namespace) -> int:
    from . import Configuration, ConfigurationLimit, FrameTask, Solver, VelocityLimit, scenes

    model = scenes.load(args.scene)
    frame = {"ur5e": "attachment_site", "panda": "tcp", "two_link": "tip"}[args.scene]
    cfg = Configuration.from_keyframe(model, "home")
    task = FrameTask(frame, orientation_cost=0.0, gain=args.kp, model=model)
    p0 = cfg.get_transform_frame_to_world(frame, "site").translation()
    target = np.eye(4)
    target[:3, 3] = p0 + np.array(args.offset)
    task.set_target(target)
    solver = Solver(
        [task],
        [VelocityLimit(model), ConfigurationLimit(model)],
        damping=args.damping,
        backend=args.backend,
    )
    dt = args.dt
    steps_per_s = round(1.0 / dt)
    print(f"qpik demo: {args.scene} '{frame}' from home to {np.round(target[:3, 3], 3)} m")
    print(f"{'t [s]':>6}  {'position error [m]':>18}")
    for k in range(round(args.duration / dt) + 1):
        if k % steps_per_s == 0:
            err = np.linalg.norm(target[:3, 3] - cfg.data.site_xpos[model.site(frame).id])
            print(f"{k * dt:6.1f}  {err:18.3e}")
        sol = solver.solve(cfg, dt)
        cfg.integrate_inplace(sol.qdot, dt)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .experiments import compare

    return compare.main(args)


def _bench(args: argparse.Namespace) -> int:
    from .experiments import bench

    return bench.main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qpik", description="QP-based differential inverse kinematics (MuJoCo + mink)."
    )
    parser.add_argument("--version", action="version", version=f"qpik {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    demo = sub.add_parser("demo", help="drive a scene's tool to a target, print the error")
    demo.add_argument("--scene", default="ur5e", choices=["ur5e", "panda", "two_link"])
    demo.add_argument(
        "--offset",
        type=float,
        nargs=3,
        default=[0.1, 0.1, -0.1],
        metavar=("DX", "DY", "DZ"),
        help="target offset from the start (m)",
    )
    demo.add_argument("--kp", type=float, default=2.0, help="task gain (1/s)")
    demo.add_argument("--damping", type=float, default=0.05, help="λ")
    demo.add_argument("--backend", default="daqp")
    demo.add_argument("--dt", type=float, default=0.002, help="s")
    demo.add_argument("--duration", type=float, default=4.0, help="s")
    demo.set_defaults(func=_demo)

    from .experiments.compare import add_arguments as add_compare

    cmp_ = sub.add_parser(
        "compare", help="pseudoinverse vs DLS vs QP at the workspace edge (plots, metrics)"
    )
    add_compare(cmp_)
    cmp_.set_defaults(func=_compare)

    from .experiments.bench import add_arguments as add_bench

    bench = sub.add_parser("bench", help="per-tick time of qpik vs mink, per backend")
    add_bench(bench)
    bench.set_defaults(func=_bench)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 0
    from .exceptions import QpikError

    try:
        return int(args.func(args) or 0)
    except QpikError as exc:
        print(f"qpik: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
