"""``qpik bench``'s second table: the reference run's QPs replayed through each
backend's persistent native path and through qpsolvers, checked as the Solver checks
them (speed-up and accuracy of the answers it would use)."""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import cast

import numpy as np

from .. import backends
from ..backends.chain import check
from .checks import Checks
from .report import Report, Table

REFERENCE = "daqp"
"""The backend every trajectory and replayed QP is compared with (exact)."""
EXACT_TOL = 1e-6
"""Largest |x − x_daqp| (rad/s) of an exact solver's checked answer."""
GAP_TOL = 1e-8
"""Largest relative objective gap to daqp's answer of an answer the Solver would use."""


def qpsolvers_name(backend: str) -> str:
    """The solver's plain name (``qpsolvers:osqp`` → ``osqp``)."""
    return backend.split(":", 1)[1] if backend.startswith("qpsolvers:") else backend


def replay(
    problems: Sequence, backends_: Sequence[str]
) -> list[tuple[str, float, float, float, int]]:
    """Each backend on the recorded problems, interleaved with the others problem by
    problem: ``(name, median µs, max |x − x_daqp|, max objective gap, rejected)``. An
    answer is checked as the Solver checks it (``backends.chain.check``); the error and
    the gap ``(f(x) − f(x_daqp)) / max(1, |f(x_daqp)|)`` are those of the answers it
    would use, ``rejected`` counts those it would hand to daqp instead. On the Panda's
    nearly flat QPs (λ_min(H) = λ² = 1e-4) an approximate answer can sit 1e-4 rad/s
    from daqp's along the flat direction with a gap of 1e-9: the gap is the measure."""
    quiet = {"qpsolvers:osqp": {"verbose": False}}
    bes = {n: backends.make(n, **quiet.get(n, {})) for n in backends_}
    reference = backends.make(REFERENCE)
    times: dict[str, list[float]] = {n: [] for n in backends_}
    error = dict.fromkeys(backends_, 0.0)
    gap = dict.fromkeys(backends_, 0.0)
    rejected = dict.fromkeys(backends_, 0)
    for i, P in enumerate(problems):
        x0 = np.zeros(P.nv)
        ref = reference.solve(P, x0).x
        order = backends_ if i % 2 == 0 else backends_[::-1]
        for n in order:
            t0 = time.perf_counter_ns()
            result = bes[n].solve(P, x0)
            times[n].append((time.perf_counter_ns() - t0) * 1e-3)
            if check(result, P, bes[n].tolerance)[1]:  # refused: daqp would answer
                rejected[n] += 1
                bes[n].reset()
                continue
            # check passed: result.x is an answer (and daqp's ref is assumed one).
            error[n] = max(error[n], float(np.abs(cast("np.ndarray", result.x) - ref).max()))
            f_ref = P.objective(ref)
            gap[n] = max(gap[n], (P.objective(result.x) - f_ref) / max(1.0, abs(f_ref)))
    return [(n, float(np.median(times[n])), error[n], gap[n], rejected[n]) for n in backends_]


REPLAY_ERROR_CHECK = "|qdot − qdot_daqp| of the replayed QPs, exact solvers"
"""The checks' labels (:class:`~qpik.benchmarks.report.Checks`)."""
REPLAY_GAP_CHECK = "objective gap to daqp's of the replayed QPs"


def replay_table(
    problems: list, names: Sequence[str], checks: Checks, report: Report | None = None
) -> None:
    """Replay the reference run's QPs through each solver's native and qpsolvers paths;
    print them and hold the checks: the answers of the solvers asked for (those that
    pass the Solver's checks) within ``EXACT_TOL`` of daqp's (exact solvers) and within
    a relative objective gap of ``GAP_TOL`` (all)."""
    print()
    print(
        f"backend call only, replaying the {len(problems)} QPs of the daqp runs "
        "(median µs; max |qdot − qdot_daqp| in rad/s of the answers that pass the "
        "Solver's checks; refused ones go to daqp):"
    )
    table = Table(
        f"Backend call only: the {len(problems)} QPs of the daqp runs replayed, median µs; "
        "err = max |qdot − qdot_daqp| (rad/s) and gap = the largest relative objective "
        "gap to daqp's answer, over the answers that pass the Solver's checks; refused: "
        "answers it would hand to daqp",
        (
            "backend",
            "native µs",
            "err",
            "gap",
            "refused",
            "qpsolvers µs",
            "err",
            "gap",
            "refused",
            "speed-up",
        ),
    )
    if report is not None:
        report.add(table)
    solvers = list(dict.fromkeys(qpsolvers_name(b) for b in names))
    paths = [*solvers, *(f"qpsolvers:{b}" for b in solvers)]
    rows = {n: (t, e, g, r) for n, t, e, g, r in replay(problems, paths)}
    for b in solvers:
        (t_n, e_n, g_n, r_n), (t_g, e_g, g_g, r_g) = rows[b], rows[f"qpsolvers:{b}"]
        print(
            f"  {b:<8}{t_n:>8.1f} µs (err {e_n:.0e}, gap {g_n:.0e}, {r_n} refused)   "
            f"qpsolvers:{b:<8}{t_g:>8.1f} µs (err {e_g:.0e}, gap {g_g:.0e}, {r_g} refused)"
            f"   speed-up {t_g / t_n:>5.1f}x"
        )
        table.add(
            b,
            f"{t_n:.1f}",
            f"{e_n:.0e}",
            f"{g_n:.0e}",
            r_n,
            f"{t_g:.1f}",
            f"{e_g:.0e}",
            f"{g_g:.0e}",
            r_g,
            f"{t_g / t_n:.1f}x",
        )
    for name in names:  # the ones asked for are held to their tolerance
        _, error, gap, _ = rows[name]
        if backends.make(name).exact:
            checks.hold(REPLAY_ERROR_CHECK, error, "≤", EXACT_TOL, unit="rad/s", where=name)
        checks.hold(REPLAY_GAP_CHECK, gap, "≤", GAP_TOL, where=name)
