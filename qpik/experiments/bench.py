"""``qpik bench``: per-tick cost of qpik against mink, measured in the same run.

Scenario (deterministic): the tool frame tracks a target moving on a circle (radius
0.1 m, period 2 s, 0.31 m/s) with fixed orientation, which also jumps 3 cm up or down
every 0.5 s (a teleop-style step, so that the speed limits bind for a few ticks), dt =
2 ms. ``ur5e``: one pose
FrameTask + ConfigurationLimit + VelocityLimit. ``panda``: FrameTask + PostureTask
(cost 1e-2) + the same limits. Damping λ² = 1e-4 on both sides (mink's ``damping``
is λ²). mink's gain α = 0.5 per tick is qpik's K = α/dt.

One tick = solve + ``integrate_inplace``. The implementations take turns in blocks of
``BLOCK`` = 20 ticks (order swapped every block, garbage collector off for both), so
machine noise hits all alike while each runs with its own data warm in cache. Figures
are medians and 95th percentiles in µs, and the ratio qpik/mink of the medians.
``qpik`` is the default solver (the closed form when it is inside the box, the backend
otherwise); ``qpik*`` forces the backend on every tick (``always_qp=True``). Also
reported: the share of ticks on which the box bound (``QP %``), the worst joint-range
and speed violations seen, and each backend's largest deviation from the daqp
trajectory. A second table replays the QPs of the run through each backend's persistent
native path and through qpsolvers.
"""

from __future__ import annotations

import argparse
import gc
import time
from collections.abc import Sequence

import mink
import numpy as np

from .. import scenes
from ..configuration import Configuration
from ..limits import ConfigurationLimit, VelocityLimit
from ..solver import Solver
from ..tasks import FrameTask, PostureTask

SITE = {"ur5e": "attachment_site", "panda": "tcp"}
DT = 0.002
ALPHA = 0.5
LAMBDA2 = 1e-4
BLOCK = 20
"""Ticks one side runs before the next takes over (each keeps its caches warm)."""


def _target(center: np.ndarray, R: np.ndarray, t: float) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = R
    w = np.pi  # rad/s: one turn in 2 s
    step = 0.03 if int(t / 0.5) % 2 else 0.0  # teleop-like 3 cm jumps: limits bind
    T[:3, 3] = center + np.array([0.1 * (np.cos(w * t) - 1.0), 0.1 * np.sin(w * t), step])
    return T


def _limits_violation(model, q_hist: np.ndarray, v_hist: np.ndarray) -> tuple[float, float]:
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    vmax = scenes.velocity_limits(model)
    dq = max(float(np.max(lo - q_hist)), float(np.max(q_hist - hi)), 0.0)
    dv = max(float(np.max(np.abs(v_hist) - vmax)), 0.0)
    return dq, dv


class _Side:
    """One implementation running the scenario: its configuration, tick, records."""

    def __init__(self, scene: str, impl: str, backend: str, ticks: int):
        self.model = model = scenes.load(scene)
        self.cfg = Configuration.from_keyframe(model, "home")
        site = SITE[scene]
        T0 = self.cfg.get_transform_frame_to_world(site, "site")
        self.center, self.R = T0.translation(), T0.rotation().as_matrix()
        self.impl, self.scene = impl, scene
        self.times = np.empty(ticks)
        self.q = np.empty((ticks, model.nq))
        self.v = np.empty((ticks, model.nv))
        self.qp_ticks = 0
        if impl == "mink":
            self.task = mink.FrameTask(
                site, "site", position_cost=1.0, orientation_cost=1.0, gain=ALPHA
            )
            self.tasks = [self.task]
            if scene == "panda":
                posture = mink.PostureTask(model, cost=1e-2)
                posture.set_target(model.key_qpos[0])
                self.tasks.append(posture)
            names = [model.joint(j).name for j in range(model.njnt)]
            vmax = scenes.velocity_limits(model)
            self.limits = [
                mink.ConfigurationLimit(model),
                mink.VelocityLimit(model, dict(zip(names, vmax))),
            ]
            self.backend = backend
        else:
            self.task = FrameTask(
                site, position_cost=1.0, orientation_cost=1.0, gain=ALPHA / DT, model=model
            )
            tasks = [self.task]
            if scene == "panda":
                posture = PostureTask(model, cost=1e-2, gain=ALPHA / DT)
                posture.set_target(model.key_qpos[0])
                tasks.append(posture)
            self.solver = Solver(
                tasks,
                [ConfigurationLimit(model), VelocityLimit(model)],
                damping=np.sqrt(LAMBDA2),
                backend=backend,
                always_qp=impl == "qpik*",
            )
            self.problems: list = []

    def tick(self, k: int, record_problem: bool = False) -> None:
        T = _target(self.center, self.R, k * DT)
        cfg = self.cfg
        if self.impl == "mink":
            self.task.set_target(mink.SE3.from_matrix(T))
            t0 = time.perf_counter_ns()
            v = mink.solve_ik(
                cfg, self.tasks, DT, self.backend, damping=LAMBDA2, limits=self.limits
            )
            cfg.integrate_inplace(v, DT)
            t1 = time.perf_counter_ns()
        else:
            self.task.set_target(T)
            t0 = time.perf_counter_ns()
            sol = self.solver.solve(cfg, DT)
            v = sol.qdot
            cfg.integrate_inplace(v, DT)
            t1 = time.perf_counter_ns()
            if sol.backend != "closed_form":
                self.qp_ticks += 1
            if record_problem:
                self.problems.append(self.solver.problem.copy())
        self.times[k] = (t1 - t0) * 1e-3
        self.q[k] = cfg.data.qpos
        self.v[k] = v


def run_case(scene: str, backend: str, ticks: int) -> dict:
    sides = {impl: _Side(scene, impl, backend, ticks) for impl in ("mink", "qpik", "qpik*")}
    order = list(sides.values())
    gc.collect()
    gc.disable()  # for every side alike: no collector pauses inside a timed tick
    try:
        for start in range(0, ticks, BLOCK):
            turn = order if (start // BLOCK) % 2 == 0 else order[::-1]
            for side in turn:
                record = side.impl == "qpik" and backend == "daqp"
                for k in range(start, min(start + BLOCK, ticks)):
                    side.tick(k, record_problem=record)
    finally:
        gc.enable()
    out = {"scene": scene, "backend": backend, "sides": sides}
    return out


def _stats(x: np.ndarray) -> tuple[float, float]:
    return float(np.median(x)), float(np.percentile(x, 95))


def replay(problems: Sequence, names: Sequence[tuple[str, str]], rounds: int = 3) -> list:
    """Median µs of each backend pair (native, qpsolvers) on the recorded problems."""
    from .. import backends

    rows = []
    for native, generic in names:
        times = {native: [], generic: []}
        for _ in range(rounds):
            bes = {n: backends.make(n) for n in (native, generic)}
            x0 = np.zeros(problems[0].nv)
            for i, P in enumerate(problems):
                pair = (native, generic) if i % 2 == 0 else (generic, native)
                for n in pair:
                    t0 = time.perf_counter_ns()
                    bes[n].solve(P, x0)
                    times[n].append((time.perf_counter_ns() - t0) * 1e-3)
        rows.append(
            (native, float(np.median(times[native])), generic, float(np.median(times[generic])))
        )
    return rows


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=int, default=2000, help="ticks per case (>= 2000)")
    p.add_argument("--scenes", nargs="+", default=["ur5e", "panda"], choices=sorted(SITE))
    p.add_argument("--backends", nargs="+", default=["daqp", "osqp", "proxqp"])


def main(args: argparse.Namespace) -> int:
    import mujoco

    print(
        f"qpik bench: mink {mink.__version__ if hasattr(mink, '__version__') else '?'}, "
        f"mujoco {mujoco.__version__}, {args.ticks} ticks per case, dt {DT} s"
    )
    head = (
        f"{'scene':<6}{'backend':<8}{'mink µs med/p95':>17}{'qpik med/p95':>15}"
        f"{'ratio':>7}{'qpik* med/p95':>15}{'ratio*':>8}{'QP %':>6}"
        f"{'range viol. mink/qpik/qpik*':>30}{'speed viol. mink/qpik/qpik*':>30}"
        f"{'Δq vs daqp':>12}"
    )
    print(head)
    print("-" * len(head))
    problems = None
    for scene in args.scenes:
        ref_q = None
        for backend in args.backends:
            res = run_case(scene, backend, args.ticks)
            s = res["sides"]
            m_med, m_p95 = _stats(s["mink"].times)
            q_med, q_p95 = _stats(s["qpik"].times)
            a_med, a_p95 = _stats(s["qpik*"].times)
            viol = {k: _limits_violation(v.model, v.q, v.v) for k, v in s.items()}
            if backend == "daqp":
                ref_q = s["qpik*"].q
                if scene == args.scenes[0]:
                    problems = [P for P in s["qpik"].problems]
            dev = float("nan") if ref_q is None else float(np.abs(s["qpik*"].q - ref_q).max())
            rv = "/".join(f"{viol[k][0]:.1e}" for k in ("mink", "qpik", "qpik*"))
            sv = "/".join(f"{viol[k][1]:.1e}" for k in ("mink", "qpik", "qpik*"))
            print(
                f"{scene:<6}{backend:<8}{m_med:>9.1f}/{m_p95:<7.1f}{q_med:>7.1f}/{q_p95:<7.1f}"
                f"{q_med / m_med:>7.2f}{a_med:>7.1f}/{a_p95:<7.1f}{a_med / m_med:>8.2f}"
                f"{100 * s['qpik'].qp_ticks / args.ticks:>6.1f}{rv:>30}{sv:>30}{dev:>12.1e}"
            )
    if problems:
        print()
        print(
            f"backend call only, replaying {len(problems)} QPs of the {args.scenes[0]} run "
            "(median µs):"
        )
        pairs = [(b, f"qpsolvers:{b}") for b in args.backends]
        for native, t_n, generic, t_g in replay(problems, pairs):
            print(
                f"  {native:<8}{t_n:>8.1f}   {generic:<18}{t_g:>8.1f}   speed-up {t_g / t_n:>5.1f}x"
            )
    return 0
