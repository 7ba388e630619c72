"""``qpik bench``: per-tick cost of qpik against mink, both timed in one run, taking turns.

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
through each backend's persistent native path and through qpsolvers. Before it, each
daqp case's whole run as one :func:`qpik.follow_path` call
(:mod:`qpik.benchmarks.path_table`), beside the per-call ticks.

The checks (:mod:`qpik.benchmarks.checks`), printed after the tables as ``check
<figure> ≤ <bound>: ok`` or ``: FAILED (<worst>, <case>)``; ``--check`` exits with
status 1 when a correctness check fails, ``--check-speed`` when a speed check does.
The speed checks: qpik's median tick at most ``RATIO_BOUND`` of mink's on the circle
cases (on the compiled path and on the NumPy reference) and ``RATIO_BOUND_COLLISION``
on the collide cases, daqp, the same run. The correctness checks hold: no limit exceeded by
more than ``LIMIT_TOL`` (qpik, qpik* and the NumPy reference); each replayed QP's
answer, where it passes the Solver's checks, within ``EXACT_TOL`` of daqp's (exact
solvers) and within a relative objective gap of ``GAP_TOL`` (all) — this per-QP replay
is the gate on the answers; the trajectory within ``EXACT_TOL`` / ``APPROX_TOL`` (exact
/ approximate solvers) of daqp's, and the compiled trajectory within ``PATH_TOL`` of
the NumPy reference's, on the circle cases only. On the reach and collide cases these
deviations are reported, not checked: at a stretched arm (or one held against a
collision row) the objective is nearly flat along some direction, so differences at the
level of the per-QP agreement, or of the rounding of a reordered sum, grow along it over
the run.

``--markdown FILE`` also writes the three tables, the compile times and the checks as
Markdown (:class:`qpik.benchmarks.report.Report`).

The bench's options, its tick and peer tables and their checks stay in one module: both
tables hold checks against the labels and tolerances defined here, which the
``--check`` help spells out, and the peer table reads the reference runs that the tick
table's case loop collects (the QP replay, its own table, is :mod:`qpik.benchmarks.replay`).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np

from .. import backends
from ..exceptions import UnknownBackendError
from ..terminal import count, progress_bar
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
from .checks import Checks, add_speed_check_argument
from .path_table import path_table
from .replay import EXACT_TOL, GAP_TOL, REFERENCE, replay_table
from .report import Report, Table, add_markdown_argument, finish, run_environment
from .tick_peers import compile_times, placo_missing

APPROX_TOL = 1e-4
"""The most an approximate solver's circle trajectory may leave daqp's (rad)."""
LIMIT_TOL = 1e-9
"""The most qpik may exceed a joint range (rad) or a speed limit (rad/s)."""
PATH_TOL = 1e-9
"""The most the compiled tick's trajectory may leave the NumPy reference's on a circle
case (rad, over the whole run): the two compute the same floats up to the order of a
few sums."""
LIMIT_CHECK = "limit excess of qpik, qpik* and qpik (NumPy)"
"""The checks' labels (:class:`~qpik.benchmarks.checks.Checks`)."""
LIMIT_UNIT = "rad or rad/s"
EXACT_PATH_CHECK = "|q − q_daqp| of the circle trajectories, exact solvers"
APPROX_PATH_CHECK = "|q − q_daqp| of the circle trajectories, approximate solvers"
COMPILED_PATH_CHECK = "|q − q_NumPy| of the compiled circle trajectories"
RATIO_BOUND = 0.40
"""The speed check on the circle cases: qpik's median tick at most this share of mink's
(daqp, the same run), on the compiled path and on the NumPy reference."""
RATIO_BOUND_COLLISION = 0.25
"""The same with collision rows (the collide cases), on the compiled path."""
RATIO_CHECK = "qpik/mink, daqp, circle cases"
REFERENCE_RATIO_CHECK = "qpik (NumPy reference)/mink, daqp, circle cases"
COLLISION_RATIO_CHECK = "qpik/mink, daqp, collision cases"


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
    p.add_argument("--ticks", type=count(1), default=2000, help="ticks per case (default 2000)")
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
        f"daqp run is more than {EXACT_TOL:g} rad/s (exact solvers) from daqp's answer or "
        f"its objective more than {GAP_TOL:g} (relative) above daqp's (the gate on the "
        f"answers), or a circle case's trajectory leaves daqp's by more than {EXACT_TOL:g} "
        f"/ {APPROX_TOL:g} rad (exact / approximate solvers) or the compiled one leaves "
        f"the NumPy reference's by more than {PATH_TOL:g} rad; the reach and collide cases' "
        "trajectory deviations are reported, not checked (a nearly flat objective at a "
        "stretched arm lets per-QP differences drift); timings are never checked",
    )
    add_speed_check_argument(p)
    add_markdown_argument(p)


def main(args: argparse.Namespace) -> int:
    import warnings

    with warnings.catch_warnings():
        # mink hands dense matrices to qpsolvers' osqp, which warns on every call.
        warnings.filterwarnings("ignore", message="Converted matrix")
        return _main(args)


def _main(args: argparse.Namespace) -> int:
    names = checked_backends(args.backends)
    report = Report("qpik bench", add_arguments, args, peers={"placo": placo_missing() is None})
    checks = Checks()
    _print_header(args.ticks)
    problems, peers = _case_table(args.scenes, names, args.ticks, checks, report)
    _peer_table(peers, checks, report)
    path_table(peers, checks, report)
    if problems:
        replay_table(problems, names, checks, report)
    print()
    checks.print()
    finish(report, checks, args.markdown)
    return checks.status(args)


_HEAD = (
    f"{'case':<14}{'backend':<16}{'mink µs med/p95':>17}{'qpik med/p95':>15}"
    f"{'ratio':>7}{'qpik* med/p95':>15}{'ratio*':>8}{'QP %':>6}"
    f"{'range viol. mink/qpik/qpik*':>30}{'speed viol. mink/qpik/qpik*':>30}"
    f"{'Δq vs daqp':>12}{'worst KKT':>11}{'rescued qpik/qpik*':>20}{'mink fails':>11}"
)
_COLUMNS = (
    "case",
    "backend",
    "mink µs med / p95",
    "qpik med / p95",
    "ratio",
    "qpik* med / p95",
    "ratio*",
    "QP %",
    "range viol. mink / qpik / qpik*",
    "speed viol. mink / qpik / qpik*",
    "Δq vs daqp",
    "worst KKT",
    "rescued qpik / qpik*",
    "mink fails",
)


def _print_header(ticks: int) -> None:
    print(f"qpik bench: {run_environment(['mink'])}; {ticks} ticks per case, dt {DT} s")
    print(_HEAD)
    print("-" * len(_HEAD))


def _case_table(
    cases: Sequence[str], names: Sequence[str], ticks: int, checks: Checks, report: Report
) -> tuple[list, dict[str, dict]]:
    """Run and print every case × backend: ``(the reference run's problems, the
    reference runs' sides by case)`` (those also ran qpik's NumPy reference and
    PlaCo)."""
    problems: list = []
    peers: dict[str, dict] = {}
    table = report.table(
        f"Per tick: median / 95th percentile in µs, {ticks} ticks per case, dt {DT} s; "
        "ratio = qpik / mink of the medians",
        _COLUMNS,
        left=2,
    )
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
            _case_row(case, backend, sides, ref, checks, table)
    bar.close()
    return problems, peers


_PEER_HEAD = (
    f"{'case':<14}{'mink':>8}{'qpik':>8}{'NumPy':>8}{'PlaCo':>8}{'qpik/mink':>11}"
    f"{'NumPy/mink':>12}{'qpik/PlaCo':>12}{'Δq qpik vs NumPy':>18}"
    f"{'viol. NumPy/PlaCo':>19}"
)
_PEER_COLUMNS = (
    "case",
    "mink",
    "qpik",
    "NumPy",
    "PlaCo",
    "qpik/mink",
    "NumPy/mink",
    "qpik/PlaCo",
    "Δq qpik vs NumPy",
    "viol. NumPy / PlaCo",
)


def _hold_ratios(checks: Checks, case: str, kind: str, med: dict[str, float]) -> None:
    """The speed checks of one case's medians (µs): :data:`RATIO_BOUND` on the circle
    cases, :data:`RATIO_BOUND_COLLISION` on the collide ones, none out of reach."""
    ratio, reference = med["qpik"] / med["mink"], med[REFERENCE_IMPL] / med["mink"]
    if not kind:
        checks.hold(RATIO_CHECK, ratio, "≤", RATIO_BOUND, where=case, speed=True)
        checks.hold(REFERENCE_RATIO_CHECK, reference, "≤", RATIO_BOUND, where=case, speed=True)
    elif kind == "collide":
        checks.hold(
            COLLISION_RATIO_CHECK, ratio, "≤", RATIO_BOUND_COLLISION, where=case, speed=True
        )


def _peer_table(peers: dict[str, dict], checks: Checks, report: Report | None = None) -> None:
    """Print the tick beside its fastest peers (the daqp runs: mink, qpik on the
    compiled path, qpik on the NumPy reference, PlaCo) and the compile times; hold the
    checks: no limit exceeded on the reference path, and on the circle cases the
    compiled trajectory within ``PATH_TOL`` of the reference's."""
    if not peers:
        return
    why = placo_missing()
    print(f"\nthe tick beside its fastest peers ({REFERENCE}; median µs, same run"
          f"{'; ' + why if why else ''}):")  # fmt: skip
    print(_PEER_HEAD)
    table = Table(
        f"The tick beside its fastest peers ({REFERENCE}): median µs per tick"
        f"{'; ' + why if why else ''}",
        _PEER_COLUMNS,
    )
    if report is not None:
        report.add(table)
    for case, s in peers.items():
        med = {k: float(np.median(v.times)) for k, v in s.items()}
        dev = float(np.abs(s["qpik"].q - s[REFERENCE_IMPL].q).max())
        if not s["qpik"].kind:
            checks.hold(COMPILED_PATH_CHECK, dev, "≤", PATH_TOL, unit="rad", where=case)
        viol = {k: max(limits_violation(v.model, v.q, v.v)) for k, v in s.items()}
        checks.hold(
            LIMIT_CHECK,
            viol[REFERENCE_IMPL],
            "≤",
            LIMIT_TOL,
            unit=LIMIT_UNIT,
            where=f"{case}/{REFERENCE_IMPL}",
        )
        _hold_ratios(checks, case, s["qpik"].kind, med)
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
        table.add(
            case,
            f"{med['mink']:.1f}",
            f"{med['qpik']:.1f}",
            f"{med[REFERENCE_IMPL]:.1f}",
            placo[0],
            f"{med['qpik'] / med['mink']:.2f}",
            f"{med[REFERENCE_IMPL] / med['mink']:.2f}",
            placo[1],
            f"{dev:.1e}",
            f"{viol[REFERENCE_IMPL]:.1e} / {placo[2]}",
        )
    cold, warm = compile_times()
    line = (
        f"compiled path: a first Solver in a new process takes {cold:.1f} s with an empty "
        f"numba cache (the kernel compiles), {warm:.2f} s with it filled (it loads)"
    )
    print(line)
    if report is not None:
        report.note(line[0].upper() + line[1:] + ".")


def _case_row(
    case: str,
    backend: str,
    s: dict,
    ref: tuple[np.ndarray, np.ndarray] | None,
    checks: Checks,
    table: Table | None = None,
) -> float:
    """Print one row and hold its checks; the ratio qpik/mink of the medians."""
    m_med, m_p95 = _stats(s["mink"].times)
    q_med, q_p95 = _stats(s["qpik"].times)
    a_med, a_p95 = _stats(s["qpik*"].times)
    viol = {k: limits_violation(v.model, v.q, v.v) for k, v in s.items()}
    for impl in ("qpik", "qpik*"):
        where = f"{case}/{backend}/{impl}"
        checks.hold(LIMIT_CHECK, max(viol[impl]), "≤", LIMIT_TOL, unit=LIMIT_UNIT, where=where)
    dev = float("nan")
    if ref is not None:
        dev = max(float(np.abs(s[k].q - r).max()) for k, r in zip(("qpik", "qpik*"), ref))
        # The reach cases are reported only (see the module docstring): the per-QP
        # replay is the gate on the answers.
        if not s["qpik"].kind:
            exact = backends.make(backend).exact
            label, tol = (EXACT_PATH_CHECK, EXACT_TOL) if exact else (APPROX_PATH_CHECK, APPROX_TOL)
            checks.hold(label, dev, "≤", tol, unit="rad", where=f"{case}/{backend}")
    rv = "/".join(f"{viol[k][0]:.1e}" for k in ("mink", "qpik", "qpik*"))
    sv = "/".join(f"{viol[k][1]:.1e}" for k in ("mink", "qpik", "qpik*"))
    kkt = max(s["qpik"].kkt_max, s["qpik*"].kkt_max)
    rescues = f"{s['qpik'].rescued}/{s['qpik*'].rescued}"
    ticks = len(s["qpik"].times)
    qp = 100 * s["qpik"].qp_ticks / ticks
    print(
        f"{case:<14}{backend:<16}{m_med:>9.1f}/{m_p95:<7.1f}{q_med:>7.1f}/{q_p95:<7.1f}"
        f"{q_med / m_med:>7.2f}{a_med:>7.1f}/{a_p95:<7.1f}{a_med / m_med:>8.2f}"
        f"{qp:>6.1f}{rv:>30}{sv:>30}{dev:>12.1e}"
        f"{kkt:>11.1e}{rescues:>20}{s['mink'].failures:>11d}"
    )
    if table is not None:
        table.add(
            case,
            backend,
            f"{m_med:.1f} / {m_p95:.1f}",
            f"{q_med:.1f} / {q_p95:.1f}",
            f"{q_med / m_med:.2f}",
            f"{a_med:.1f} / {a_p95:.1f}",
            f"{a_med / m_med:.2f}",
            f"{qp:.1f}",
            rv.replace("/", " / "),
            sv.replace("/", " / "),
            f"{dev:.1e}",
            f"{kkt:.1e}",
            rescues.replace("/", " / "),
            s["mink"].failures,
        )
    return q_med / m_med
