"""``qpik bench``: per-tick cost of qpik against mink, measured in the same run.

Scenario (deterministic): the tool frame tracks a target moving on a circle (radius
0.1 m, period 2 s, 0.31 m/s) with fixed orientation, which also jumps 3 cm up or down
every 0.5 s (a teleop-style step, so that the speed limits bind for a few ticks), dt =
2 ms. The ``panda-reach`` case holds a target 0.7 m beyond the hand, out of reach, so
that joints run into their ranges (the range-violation column); ``ur5e-collide`` adds
a collision-avoidance limit on ten geom pairs to both sides and lowers the circle
toward the floor (:mod:`qpik.benchmarks.cases`). ``ur5e``: one pose
FrameTask + ConfigurationLimit + VelocityLimit. ``panda``: FrameTask + PostureTask
(cost 1e-2, target the scene's home keyframe) + the same limits. Both start at the
home keyframe (:func:`qpik.scenes.facts`). Damping λ² = 1e-4 on both sides (mink's
``damping`` is λ²). mink's gain α = 0.5 per tick is qpik's K = α/dt.

Backends are names of :func:`qpik.backends.available` except ``closed_form`` (it cannot
hold the limits as constraints), checked before anything runs; mink gets the same
solver by its qpsolvers name (``qpsolvers:osqp`` → ``osqp``). daqp, the reference,
runs first.

One tick = solve + ``integrate_inplace`` (qpik: ``Controller.step`` with no listeners,
i.e. ``Solver.solve`` then the kinematic plant's ``integrate_inplace``; the timed
region is exactly that call). The implementations take turns in blocks of ``BLOCK`` =
20 ticks (order swapped every block, garbage collector off for both), so machine noise
hits all alike while each runs with its own data warm in cache. Figures are medians and
95th percentiles in µs, and the ratio qpik/mink of the medians. ``qpik`` is the default
solver (the closed form when it is inside the box, the backend otherwise); ``qpik*``
forces the backend on every tick (``always_qp=True``). Also reported: the share of
ticks on which the box bound (``QP %``), the worst joint-range and speed violations
seen, the worst checked KKT residual of qpik's QP ticks (``Solution.kkt_residual``),
the ticks on which daqp rescued a failed answer of the chosen backend, and each
backend's largest deviation from the daqp trajectory.

The daqp runs also time qpik's Solver on its NumPy reference (the compiled path off)
and PlaCo (:mod:`qpik.benchmarks.tick_peers`), in the same turns: a second table gives
their medians, the ratios qpik/mink, NumPy/mink and qpik/PlaCo, the largest distance
between the compiled and the reference trajectory and the reference's and PlaCo's worst
limit excess; below it, the time a first compiled Solver takes in a fresh process, with
an empty and with a filled numba cache. A third table replays the QPs of the daqp run
through each backend's persistent native path and through qpsolvers.

What ``--check`` holds (timings never): no limit exceeded by more than ``LIMIT_TOL``;
each replayed QP's answer, where it passes the Solver's checks, within ``EXACT_TOL`` of
daqp's (exact solvers) and within a relative objective gap of ``GAP_TOL`` (all) — this
per-QP replay is the gate on the answers; and the trajectory within ``EXACT_TOL`` /
``APPROX_TOL`` (exact / approximate solvers) of daqp's on the circle cases only. On the
reach and collide cases the trajectory deviation is reported, not checked, for every
solver: at a
stretched arm the objective is nearly flat, and differences at the level of the
per-QP agreement (3e-12 for quadprog) grow to ~1e-2 rad over 2000 ticks. The compiled
trajectory is held within ``PATH_TOL`` of the reference's on the circle cases, and the
reference keeps every limit; at a stretched arm (the reach case) the same flat
objective turns the rounding of a reordered sum in the rows into a visible deviation,
reported only.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from .. import backends
from ..exceptions import UnknownBackendError
from ..terminal import progress_bar
from .cases import (  # noqa: F401 - the scenario's names, read by tests as bench.X
    BLOCK,
    CASES,
    DT,
    REFERENCE_IMPL,
    Side,
    limits_violation,
    moving_target,
    rescued,
    run_case,
)
from .replay import EXACT_TOL, GAP_TOL, REFERENCE, replay_table
from .tick_peers import compile_times, placo_missing

APPROX_TOL = 1e-4
LIMIT_TOL = 1e-9
RATIO_TARGET = 0.40
"""Single-tick target: median qpik/mink with daqp, same run."""
RATIO_TARGET_COLLISION = 0.5
"""The same with a collision-avoidance limit on 10 geom pairs on both sides."""
PATH_TOL = 1e-9
"""The most the compiled tick's trajectory may leave the NumPy reference's on a circle
case (rad, over the whole run): the two compute the same floats up to the order of a
few sums."""


def checked_backends(names: Sequence[str]) -> list[str]:
    """``names`` without repeats, the reference first.

    Raises:
        UnknownBackendError: a name not in :func:`qpik.backends.available` (or
            ``closed_form``, which cannot hold the limits as constraints); lists the
            valid ones.
    """
    valid = [n for n in backends.available() if n != backends.CLOSED_FORM]
    for name in names:
        if name not in valid:
            raise UnknownBackendError("bench backend", name, valid)
    return sorted(dict.fromkeys(names), key=lambda n: n != REFERENCE)


def _stats(x: np.ndarray) -> tuple[float, float]:
    return float(np.median(x)), float(np.percentile(x, 95))


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=int, default=2000, help="ticks per case (default 2000)")
    p.add_argument(
        "--scenes",
        nargs="+",
        default=["ur5e", "panda", "panda-reach", "ur5e-collide"],
        choices=CASES,
        help="cases: the circle scenario on a scene, or '<scene>-reach' (target out of "
        "reach: joints run into their ranges)",
    )
    p.add_argument(
        "--backends",
        nargs="+",
        default=["daqp", "osqp", "proxqp"],
        help="names of qpik.backends.available() except closed_form (mink gets the same "
        "solver by its qpsolvers name); daqp, the reference, runs first",
    )
    p.add_argument(
        "--check",
        action="store_true",
        help=f"exit 1 if qpik exceeds a limit by > {LIMIT_TOL:g}, a replayed QP of the "
        f"daqp run is more than {EXACT_TOL:g} rad/s (exact solvers) / {APPROX_TOL:g} "
        "rad/s (approximate ones) from daqp's answer (the gate on the answers), or a "
        "circle case's trajectory leaves daqp's by more than the same in rad; the reach "
        "cases' trajectory deviation is reported, not checked (a nearly flat objective "
        "at a stretched arm lets per-QP differences drift); timings are never checked",
    )


def main(args: argparse.Namespace) -> int:
    import warnings

    with warnings.catch_warnings():
        # mink hands dense matrices to qpsolvers' osqp, which warns on every call.
        warnings.filterwarnings("ignore", message="Converted matrix")
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    if args.ticks < 1:
        raise SystemExit("qpik bench: --ticks must be >= 1")
    names = checked_backends(args.backends)
    _print_header(args.ticks)
    ratios, problems, failures, peers = _case_table(args.scenes, names, args.ticks)
    failures += _peer_table(peers)
    speedups: dict[str, float] = {}
    if problems:
        speedups, replay_failures = replay_table(problems, names)
        failures += replay_failures
    print()
    _print_targets(ratios, speedups)
    if failures:
        print("FAILED: " + "; ".join(failures))
        return 1 if args.check else 0
    print(
        f"limits held (<= {LIMIT_TOL:g}); replayed answers agree with daqp's (<= "
        f"{EXACT_TOL:g} rad/s exact solvers, objective gap <= {GAP_TOL:g} all), and so do "
        f"the circle cases' trajectories (<= {EXACT_TOL:g} / {APPROX_TOL:g} rad)"
    )
    return 0


_HEAD = (
    f"{'case':<14}{'backend':<16}{'mink µs med/p95':>17}{'qpik med/p95':>15}"
    f"{'ratio':>7}{'qpik* med/p95':>15}{'ratio*':>8}{'QP %':>6}"
    f"{'range viol. mink/qpik/qpik*':>30}{'speed viol. mink/qpik/qpik*':>30}"
    f"{'Δq vs daqp':>12}{'worst KKT':>11}{'rescued qpik/qpik*':>20}{'mink fails':>11}"
)


def _print_header(ticks: int) -> None:
    print(f"qpik bench: {run_environment(['mink'])}; {ticks} ticks per case, dt {DT} s")
    print(_HEAD)
    print("-" * len(_HEAD))


def _case_table(
    cases: Sequence[str], names: Sequence[str], ticks: int
) -> tuple[dict[tuple[str, str], float], list, list[str], dict[str, dict]]:
    """Run and print every case × backend: ``(ratios qpik/mink, the reference run's
    problems, failures, the reference runs' sides by case)`` (those also ran qpik's NumPy
    reference and PlaCo)."""
    ratios: dict[tuple[str, str], float] = {}
    problems: list = []
    failures: list[str] = []
    peers: dict[str, dict] = {}
    # One step per case × backend, between the timed runs (never inside a timed tick).
    bar = progress_bar(len(cases) * len(names), "run", "qpik bench")
    for case in cases:
        ref = None  # the reference's trajectories (qpik, qpik*) on this case
        for backend in names:
            sides = run_case(case, backend, ticks, peers=backend == REFERENCE)["sides"]
            bar.update()
            if backend == REFERENCE:
                ref = (sides["qpik"].q, sides["qpik*"].q)
                problems.extend(sides["qpik"].problems)
                peers[case] = sides
            ratios[(case, backend)], row_failures = _case_row(case, backend, sides, ref)
            failures += row_failures
    bar.close()
    return ratios, problems, failures, peers


_PEER_HEAD = (
    f"{'case':<14}{'mink':>8}{'qpik':>8}{'NumPy':>8}{'PlaCo':>8}{'qpik/mink':>11}"
    f"{'NumPy/mink':>12}{'qpik/PlaCo':>12}{'Δq qpik vs NumPy':>18}"
    f"{'viol. NumPy/PlaCo':>19}"
)


def _peer_table(peers: dict[str, dict]) -> list[str]:
    """Print the tick beside its fastest peers (the daqp runs: mink, qpik on the
    compiled path, qpik on the NumPy reference, PlaCo) and the compile times; return
    the failures: a limit exceeded on the reference path, or a circle case whose
    compiled trajectory leaves the reference's by more than ``PATH_TOL``."""
    if not peers:
        return []
    failures: list[str] = []
    why = placo_missing()
    print(f"\nthe tick beside its fastest peers ({REFERENCE}; median µs, same run"
          f"{'; ' + why if why else ''}):")  # fmt: skip
    print(_PEER_HEAD)
    for case, s in peers.items():
        med = {k: float(np.median(v.times)) for k, v in s.items()}
        dev = float(np.abs(s["qpik"].q - s[REFERENCE_IMPL].q).max())
        if not s["qpik"].kind and not dev <= PATH_TOL:
            failures.append(f"{case}: the compiled trajectory is {dev:.1e} rad from NumPy's")
        viol = {k: max(limits_violation(v.model, v.q, v.v)) for k, v in s.items()}
        if viol[REFERENCE_IMPL] > LIMIT_TOL:
            failures.append(
                f"{case}/{REFERENCE_IMPL}: limit exceeded by {viol[REFERENCE_IMPL]:.1e}"
            )
        placo = ("-", "-", "-")  # PlaCo's median, ratio and violation, where it ran
        if "placo" in med:
            p = med["placo"]
            placo = (f"{p:.1f}", f"{med['qpik'] / p:.2f}", f"{viol['placo']:.1e}")
        print(
            f"{case:<14}{med['mink']:>8.1f}{med['qpik']:>8.1f}{med[REFERENCE_IMPL]:>8.1f}"
            f"{placo[0]:>8}{med['qpik'] / med['mink']:>11.2f}"
            f"{med[REFERENCE_IMPL] / med['mink']:>12.2f}{placo[1]:>12}"
            f"{dev:>18.1e}{viol[REFERENCE_IMPL]:>11.1e}/{placo[2]}"
        )
    cold, warm = compile_times()
    print(f"compiled path: a first Solver in a new process takes {cold:.1f} s with an empty "
          f"numba cache (the kernel compiles), {warm:.2f} s with it filled (it loads)")  # fmt: skip
    return failures


def _case_row(
    case: str, backend: str, s: dict, ref: tuple[np.ndarray, np.ndarray] | None
) -> tuple[float, list[str]]:
    """Print one row; ``(ratio qpik/mink, failures)``."""
    failures = []
    m_med, m_p95 = _stats(s["mink"].times)
    q_med, q_p95 = _stats(s["qpik"].times)
    a_med, a_p95 = _stats(s["qpik*"].times)
    viol = {k: limits_violation(v.model, v.q, v.v) for k, v in s.items()}
    for impl in ("qpik", "qpik*"):
        if max(viol[impl]) > LIMIT_TOL:
            failures.append(f"{case}/{backend}/{impl}: limit exceeded by {max(viol[impl]):.1e}")
    dev = float("nan")
    if ref is not None:
        dev = max(float(np.abs(s[k].q - r).max()) for k, r in zip(("qpik", "qpik*"), ref))
        # The reach cases are reported only (see the module docstring): the per-QP
        # replay is the gate on the answers.
        tol = EXACT_TOL if backends.make(backend).exact else APPROX_TOL
        if not s["qpik"].kind and not dev <= tol:
            failures.append(f"{case}/{backend}: trajectory {dev:.1e} rad from daqp's")
    rv = "/".join(f"{viol[k][0]:.1e}" for k in ("mink", "qpik", "qpik*"))
    sv = "/".join(f"{viol[k][1]:.1e}" for k in ("mink", "qpik", "qpik*"))
    kkt = max(s["qpik"].kkt_max, s["qpik*"].kkt_max)
    rescues = f"{s['qpik'].rescued}/{s['qpik*'].rescued}"
    ticks = len(s["qpik"].times)
    print(
        f"{case:<14}{backend:<16}{m_med:>9.1f}/{m_p95:<7.1f}{q_med:>7.1f}/{q_p95:<7.1f}"
        f"{q_med / m_med:>7.2f}{a_med:>7.1f}/{a_p95:<7.1f}{a_med / m_med:>8.2f}"
        f"{100 * s['qpik'].qp_ticks / ticks:>6.1f}{rv:>30}{sv:>30}{dev:>12.1e}"
        f"{kkt:>11.1e}{rescues:>20}{s['mink'].failures:>11d}"
    )
    return q_med / m_med, failures


def _print_targets(ratios: dict[tuple[str, str], float], speedups: dict[str, float]) -> None:
    for (case, backend), r in ratios.items():
        kind = case.partition("-")[2]
        if backend != REFERENCE or kind == "reach":  # the targets: circle and collide
            continue
        target = RATIO_TARGET_COLLISION if kind == "collide" else RATIO_TARGET
        print(
            f"target qpik/mink <= {target} with daqp on {case}: {r:.2f} "
            f"({'met' if r <= target else 'not met'})"
        )
    for name in ("osqp",):  # proxqp's target is retired: its own solve bounds it at ~4x
        if name in speedups:
            x = speedups[name]
            print(
                f"target persistent {name} >= 5x qpsolvers: {x:.1f}x "
                f"({'met' if x >= 5 else 'not met'})"
            )


def run_environment(dists: Sequence[str]) -> str:
    """What a benchmark ran on, for its header: the versions of ``dists`` (distribution
    names) and MuJoCo, the Python, the machine and its usable CPUs."""
    import os
    import platform
    from importlib import metadata

    import mujoco

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "?"

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    parts = [f"{d} {version(d)}" for d in dists] + [f"mujoco {mujoco.__version__}"]
    return (
        ", ".join(parts) + f", {platform.python_implementation()} "
        f"{platform.python_version()}, {platform.machine()} x{cpus}"
    )
