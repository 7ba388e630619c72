"""The ``qpik`` command."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

import numpy as np

from . import __version__


def _demo(args: argparse.Namespace) -> int:
    from . import (
        Configuration,
        ConfigurationLimit,
        Controller,
        FrameTask,
        Solver,
        VelocityLimit,
        scenes,
    )

    model, facts = scenes.load(args.scene), scenes.facts(args.scene)
    frame, frame_type = facts.tool_frame, facts.tool_frame_type
    cfg = Configuration.from_keyframe(model, facts.home_keyframe)
    task = FrameTask(frame, frame_type, orientation_cost=0.0, gain=args.kp, model=model)
    target = np.eye(4)
    target[:3, 3] = cfg.get_transform_frame_to_world(frame, frame_type).translation()
    target[:3, 3] += np.array(args.offset)
    task.set_target(target)
    solver = Solver(
        [task],
        [VelocityLimit(model), ConfigurationLimit(model)],
        damping=args.damping,
        backend=args.backend,
    )
    ctrl = Controller(solver, cfg, args.dt)
    ticks_per_s = round(1.0 / ctrl.dt)

    def report(c: Controller) -> None:  # once a second, before the tick
        if c.ticks % ticks_per_s == 0:
            p = c.configuration.get_transform_frame_to_world(frame, frame_type).translation()
            print(f"{c.time:6.1f}  {np.linalg.norm(target[:3, 3] - p):18.3e}")

    goal = np.round(target[:3, 3], 3)
    print(f"qpik demo: {args.scene} '{frame}' from {facts.home_keyframe} to {goal} m")
    print(f"{'t [s]':>6}  {'position error [m]':>18}")
    ctrl.run(round(args.duration / ctrl.dt) + 1, before_tick=report)
    return 0


def _compare(args: argparse.Namespace) -> int:
    from .experiments import compare_cli

    return compare_cli.main(args)


def _bench(args: argparse.Namespace) -> int:
    from .experiments import bench

    return bench.main(args)


def _bench_ik(args: argparse.Namespace) -> int:
    from .experiments import bench_ik

    return bench_ik.main(args)


def _soak(args: argparse.Namespace) -> int:
    from .experiments import soak_cli

    return soak_cli.main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="qpik", description="QP-based differential inverse kinematics (MuJoCo + mink)."
    )
    parser.add_argument("--version", action="version", version=f"qpik {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    demo = sub.add_parser("demo", help="drive a scene's tool to a target, print the error")
    from .scenes import names as scene_names

    demo.add_argument("--scene", default="ur5e", choices=scene_names())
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

    from .experiments.compare_cli import add_arguments as add_compare

    cmp_ = sub.add_parser(
        "compare", help="pseudoinverse vs DLS vs QP at the workspace edge (plots, metrics)"
    )
    add_compare(cmp_)
    cmp_.set_defaults(func=_compare)

    from .experiments.bench import add_arguments as add_bench

    bench = sub.add_parser(
        "bench",
        help="per-tick time of qpik vs mink, per backend; 'bench ik': whole IK vs its peers",
    )
    add_bench(bench)
    bench.set_defaults(func=_bench)
    # `qpik bench ik [options]`; without it, `qpik bench [options]` is the tick bench.
    from .experiments.bench_ik import add_arguments as add_bench_ik

    bench_sub = bench.add_subparsers(dest="bench_command", metavar="{ik}")
    bench_ik = bench_sub.add_parser(
        "ik", help="whole-configuration IK: qpik vs a mink loop, TRAC-IK and RTB's ik_LM"
    )
    add_bench_ik(bench_ik)
    bench_ik.set_defaults(func=_bench_ik)

    from .experiments.soak_cli import add_arguments as add_soak

    soak = sub.add_parser(
        "soak", help="long seeded runs checking every limit, answer and exception"
    )
    add_soak(soak)
    soak.set_defaults(func=_soak)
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
