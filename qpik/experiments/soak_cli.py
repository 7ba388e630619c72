"""``qpik soak`` on the command line: the cases, the summary table, the exit code (the
scenario is in :mod:`qpik.experiments.soak`, its checks in
:mod:`qpik.experiments.soak_checks`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from .. import backends, scenes
from ..terminal import count, progress_bar
from .soak import ACCEL, DT, JUMP_S, MODES, SCENARIOS, TOL, Report, run_case


def cases(
    scenes_: Sequence[str], backends_: Sequence[str], modes: Sequence[str]
) -> list[tuple[str, str, str]]:
    """``(scene, backend, mode)`` of a soak: every backend in "qp" mode; "clip" and
    "scale" once per scene (their command comes from the closed form, not a backend)."""
    out = []
    for scene in scenes_:
        out += [(scene, b, "qp") for b in backends_ if "qp" in modes]
        out += [(scene, "closed_form", m) for m in modes if m != "qp"]
    return out


_SCENE = max(7, *(len(name) + 1 for name in scenes.names()))
"""Width of the scene column: the longest shipped scene name and a space."""


def format_table(reports: Sequence[Report]) -> str:
    """The soak summary: the header, then one row per case."""
    return "\n".join([*_head(), *(_row(r) for r in reports)])


def _head() -> list[str]:
    """The table's header and its rule."""
    head = (
        f"{'scene':<{_SCENE}}{'backend':<18}{'mode':<6}{'ticks':>9}{'QP':>9}{'rescued':>8}"
        f"{'fallb.':>7}{'inacc.':>7}{'exc.':>5}{'NaN':>5}{'range':>9}{'speed':>9}"
        f"{'accel':>9}{'worst KKT':>11}{'checked':>8}{'worst gap':>11}{'yields':>7}"
        f"{'at range':>9}{'relaxed':>8}{'cart.':>9}{'chatter':>8}{'s':>7}  verdict"
    )
    return [head, "-" * len(head)]


def _row(r: Report) -> str:
    """One case's row."""
    verdict = "ok" if r.ok else f"FAILED ({r.first_problem})"
    return (
        f"{r.scene:<{_SCENE}}{r.backend:<18}{r.mode:<6}{r.ticks:>9}{r.qp_ticks:>9}"
        f"{r.rescued:>8}{r.fallbacks:>7}{r.inaccurate:>7}{r.exceptions:>5}"
        f"{r.non_finite:>5}{r.worst_range:>9.1e}{r.worst_speed:>9.1e}"
        f"{r.worst_accel:>9.1e}{r.worst_kkt:>11.1e}{r.verified:>8}{r.worst_gap:>11.1e}"
        f"{r.yields:>7}{r.range_ticks:>9}{r.relaxed:>8}{r.worst_cartesian:>9.1e}"
        f"{r.counts.get('chatter', 0):>8}{r.seconds:>7.1f}  {verdict}"
    )


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=count(1), default=20000, help="ticks per case (default 20000)")
    p.add_argument(
        "--scenes", nargs="+", default=["ur5e", "panda"], choices=scenes.names(), help="scenes"
    )
    p.add_argument(
        "--backends",
        nargs="+",
        default=None,
        help="QP backends (default: daqp, osqp, proxqp, quadprog, clarabel where installed)",
    )
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--seed", type=count(0), default=0)
    p.add_argument("--scenario", default="jumps", choices=SCENARIOS)
    p.add_argument(
        "--no-progress",
        action="store_true",
        help="no progress bar (there is none either when stderr is not a terminal)",
    )


DEFAULT_BACKENDS = ("daqp", "osqp", "proxqp", "quadprog", "clarabel")


def main(args: argparse.Namespace) -> int:
    """Run the soak; exit 1 on any violation, NaN, exception or unchecked answer.

    The table's header comes first and each case's row as soon as that case is done
    (once: a run stopped early keeps the rows it printed), then the verdict.

    Raises:
        UnknownBackendError: a name in ``--backends`` that is not an installed QP
            backend (the ``qpik`` command turns it into a usage error, exit 2).
    """
    from ..exceptions import UnknownBackendError

    have = backends.available()
    chosen = args.backends or [b for b in DEFAULT_BACKENDS if b in have]
    for name in chosen:
        if name not in have or name == backends.CLOSED_FORM:
            valid = [n for n in have if n != backends.CLOSED_FORM]
            raise UnknownBackendError("QP backend", name, valid)
    todo = cases(args.scenes, chosen, args.modes)
    print(
        f"qpik soak ({args.scenario}): {len(todo)} cases x {args.ticks} ticks, seed "
        f"{args.seed}, dt {DT} s, targets jump every {JUMP_S} s, acceleration limit "
        f"{ACCEL} rad/s²"
    )
    print("\n".join(_head()))
    reports = _run_all(todo, args.ticks, args.seed, not args.no_progress, args.scenario)
    failed = [r for r in reports if not r.ok]
    if failed:
        print(f"FAILED: {len(failed)} of {len(reports)} cases")
        return 1
    print(f"all {len(reports)} cases held: 0 violations > {TOL:g}, 0 NaN, 0 exceptions")
    return 0


def _run_all(
    todo: Sequence[tuple[str, str, str]], ticks: int, seed: int, progress: bool, scenario: str
) -> list[Report]:
    """Run the cases in order, printing each one's row when it is done; the bar (on a
    terminal only, and not with ``progress=False``) counts the ticks of all cases."""
    bar = progress_bar(len(todo) * ticks, "tick", unit_scale=True, quiet=not progress)
    reports = []
    try:
        for scene, backend, mode in todo:
            bar.set_description(f"{scene} {backend} {mode}")
            reports.append(run_case(scene, backend, mode, ticks, seed, bar.update, scenario))
            if bar.disable:
                print(_row(reports[-1]), flush=True)
            else:  # above the bar, which is drawn again below it
                bar.write(_row(reports[-1]))
    finally:
        bar.close()
    return reports
