"""``qpik bench servo``: the cost of a physics step under the joint servo, against a bare
``mj_step`` loop measured in the same run.

The scenario is the servo's own use: differential IK (pose task, range and speed
limits) at 500 Hz moves the tool around a 10 cm circle, its commands executed by a
:class:`~qpik.servo.PhysicsPlant` at 2 kHz (four physics steps per control period).
Each period is timed twice, interleaved: ``PhysicsPlant.apply`` (the servo's law before
every step, the period's bookkeeping, the configuration updated to the measured ``q``)
and, from the same state with the same ``ctrl`` held, a bare loop of four
``mujoco.mj_step`` calls — the cost of a step depends on the state (contacts, limits),
so both see the same ones. The IK solve is not timed. Each arm runs twice: with the
servo's law in compiled code (:mod:`qpik.compiled.servo`) and on its NumPy/Python
reference (``QPIK_PURE=1`` while the plant is made). Figures are medians per physics
step; the ratio's target is ≤ :data:`TARGET_RATIO` on the compiled path. Timings are
figures, never a test.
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
from ..servo import JointServo, PhysicsPlant
from ..solver import Solver
from ..tasks import FrameTask
from .cli import run_environment
from .tick_peers import reference_path

PHYSICS_DT = 0.0005
"""s: physics at 2 kHz."""
CONTROL_DT = 0.002
"""s: control at 500 Hz."""
TARGET_RATIO = 1.3
"""Servo step / bare ``mj_step``: the target ratio (the law in compiled code)."""


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=int, default=1500, help="control periods per arm")


def main(args: argparse.Namespace) -> int:
    if args.ticks < 1:
        raise SystemExit("qpik bench servo: --ticks must be >= 1")
    print(f"qpik bench servo: {run_environment([])}")
    print(
        f"physics {PHYSICS_DT * 1e3:g} ms, control {CONTROL_DT * 1e3:g} ms, "
        f"{args.ticks} periods per arm; median µs per physics step"
    )
    print(f"{'scene':<8}{'law':<14}{'servo step':>12}{'bare mj_step':>14}{'ratio':>8}")
    ratios = {}
    for scene in ("ur5e", "panda"):
        for law in ("compiled", "NumPy"):
            with reference_path() if law == "NumPy" else contextlib.nullcontext():
                servo_us, bare_us = run(scene, args.ticks)
            if law == "compiled":
                ratios[scene] = servo_us / bare_us
            print(f"{scene:<8}{law:<14}{servo_us:>12.2f}{bare_us:>14.2f}{servo_us / bare_us:>8.2f}")
    for scene, r in ratios.items():
        verdict = "met" if r <= TARGET_RATIO else "not met"
        target = f"target servo step <= {TARGET_RATIO:g}x a bare mj_step on {scene}"
        print(f"{target}: {r:.2f} ({verdict})")
    return 0


def run(scene: str, ticks: int) -> tuple[float, float]:
    """``(servo µs, bare µs)`` per physics step on ``scene`` (module docstring)."""
    model = scenes.load(scene)
    model.opt.timestep = PHYSICS_DT
    facts = scenes.facts(scene)
    cfg = Configuration.from_keyframe(model, facts.home_keyframe)
    frame = (facts.tool_frame, facts.tool_frame_type)
    task = FrameTask(*frame, gain=20.0, model=model)
    T0 = cfg.get_transform_frame_to_world(*frame).as_matrix()
    solver = Solver([task], [ConfigurationLimit(model), VelocityLimit(model)], damping=0.01)
    plant = PhysicsPlant(JointServo(model))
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
            bare.ctrl[:] = plant.data.ctrl  # the servo's torque, held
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
