"""``qpik bench servo``: the cost of a physics step under the joint servo, against a bare
``mj_step`` loop timed in the same process, period by period.

The scenario is the servo's own use: differential IK (pose task, range and speed
limits) at 500 Hz moves the tool around a 10 cm circle, its commands executed by a
:class:`~qpik.servo.PhysicsPlant` at 2 kHz (four physics steps per control period).
Each period is timed twice, interleaved: ``PhysicsPlant.apply`` (the servo's law before
every step, the period's bookkeeping, the configuration updated to the measured ``q``)
and, from the same state with the same ``ctrl`` held, a bare loop of four
``mujoco.mj_step`` calls — the cost of a step depends on the state (contacts, limits),
so both see the same ones. The IK solve is not timed. Each arm runs four times: with
the servo's law in compiled code (:mod:`qpik.compiled.servo`) and on its NumPy/Python
reference (``QPIK_PURE=1`` while the plant is made), and with the law inside MuJoCo
(:class:`~qpik.servo.ActuatorServo`: PD actuators and MuJoCo's gravity compensation,
its period compiled, and on its Python reference), the bare loop then stepping the arm
with its torque motors holding the period's last joint torques. Figures are medians per
physics step and their ratio (servo / bare). Timings are figures, never checked; ``--markdown
FILE`` also writes the table as Markdown (:class:`qpik.benchmarks.report.Report`).
"""

from __future__ import annotations

import argparse
import contextlib
import gc
import time

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration
from ..limits import ConfigurationLimit, VelocityLimit
from ..servo import ActuatorServo, JointServo, PhysicsPlant
from ..solver import Solver
from ..tasks import FrameTask
from ..terminal import count
from .report import Report, add_markdown_argument, finish, run_environment
from .tick_peers import reference_path

PHYSICS_DT = 0.0005
"""s: physics at 2 kHz."""
CONTROL_DT = 0.002
"""s: control at 500 Hz."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=count(1), default=1500, help="control periods per arm")
    add_markdown_argument(p)


def main(args: argparse.Namespace) -> int:
    print(f"qpik bench servo: {run_environment([])}")
    print(
        f"physics {PHYSICS_DT * 1e3:g} ms, control {CONTROL_DT * 1e3:g} ms, "
        f"{args.ticks} periods per arm; median µs per physics step"
    )
    print(f"{'scene':<8}{'law':<18}{'servo step':>12}{'bare mj_step':>14}{'ratio':>8}")
    report = Report("qpik bench servo", add_arguments, args)
    table = report.table(
        f"Physics {PHYSICS_DT * 1e3:g} ms, control {CONTROL_DT * 1e3:g} ms, {args.ticks} "
        "periods per arm: median µs per physics step",
        ("scene", "law", "servo step", "bare mj_step", "ratio"),
        left=2,
    )
    for scene in ("ur5e", "panda"):
        for law in LAWS:
            with reference_path() if "NumPy" in law else contextlib.nullcontext():
                servo_us, bare_us = run(scene, args.ticks, inside="MuJoCo" in law)
            print(f"{scene:<8}{law:<18}{servo_us:>12.2f}{bare_us:>14.2f}{servo_us / bare_us:>8.2f}")
            table.add(scene, law, f"{servo_us:.2f}", f"{bare_us:.2f}", f"{servo_us / bare_us:.2f}")
    finish(report, None, args.markdown)
    return 0


LAWS = ("compiled", "NumPy", "in MuJoCo", "in MuJoCo, NumPy")
"""The table's rows per arm: the law in qpik, compiled and on its reference, then the
law inside MuJoCo's actuators, compiled and on its reference."""


def run(scene: str, ticks: int, inside: bool = False) -> tuple[float, float]:
    """``(servo µs, bare µs)`` per physics step on ``scene`` (module docstring), the law
    in qpik or, with ``inside``, in MuJoCo's actuators."""
    model = scenes.load(scene)
    model.opt.timestep = PHYSICS_DT
    if inside:
        servo = ActuatorServo(scene)
        servo.model.opt.timestep = PHYSICS_DT
        plant = PhysicsPlant(servo)
    else:
        plant = PhysicsPlant(JointServo(model))
    facts = scenes.facts(scene)
    cfg = Configuration.from_keyframe(plant.model, facts.home_keyframe)
    frame = (facts.tool_frame, facts.tool_frame_type)
    task = FrameTask(*frame, gain=20.0, model=model)
    T0 = cfg.get_transform_frame_to_world(*frame).as_matrix()
    solver = Solver([task], [ConfigurationLimit(model), VelocityLimit(model)], damping=0.01)
    plant.reset(cfg)
    n = plant.steps_per_period(CONTROL_DT)
    bare = mujoco.MjData(model)
    servo_ns, bare_ns = np.empty(ticks), np.empty(ticks)
    gc.collect()
    gc.disable()  # alike for both: no collector pauses inside a timed period
    try:
        for k in range(ticks):
            task.set_target(_circle(T0, k * CONTROL_DT))
            qdot = solver.solve(cfg, CONTROL_DT).qdot
            _copy_state(plant.data, bare)
            t0 = time.perf_counter_ns()
            plant.apply(cfg, qdot, CONTROL_DT)
            t1 = time.perf_counter_ns()
            # The period's last torques, held (ctrl = τ: the scenes' motors, gear 1).
            bare.ctrl[:] = plant.data.qfrc_actuator if inside else plant.data.ctrl
            t2 = time.perf_counter_ns()
            for _ in range(n):
                mujoco.mj_step(model, bare)
            t3 = time.perf_counter_ns()
            servo_ns[k], bare_ns[k] = t1 - t0, t3 - t2
    finally:
        gc.enable()
    return float(np.median(servo_ns)) / n / 1e3, float(np.median(bare_ns)) / n / 1e3


def _circle(T0: np.ndarray, t: float) -> np.ndarray:
    """The tool's target at ``t`` s: a 10 cm circle in 2 s from the home pose."""
    T = T0.copy()
    w = np.pi
    T[:3, 3] += 0.1 * np.array([np.cos(w * t) - 1.0, np.sin(w * t), 0.0])
    return T


def _copy_state(src: mujoco.MjData, dst: mujoco.MjData) -> None:
    dst.time = src.time
    dst.qpos[:] = src.qpos
    dst.qvel[:] = src.qvel
    dst.qacc_warmstart[:] = src.qacc_warmstart
