"""``qpik soak`` on the command line: the cases, the summary table, the exit code (the
scenario and its checks are in :mod:`qpik.experiments.soak`)."""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from .. import backends, scenes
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


def format_table(reports: Sequence[Report]) -> str:
    """The soak summary, one row per case."""
    head = (
        f"{'scene':<7}{'backend':<18}{'mode':<6}{'ticks':>9}{'QP':>9}{'rescued':>8}"
        f"{'fallb.':>7}{'inacc.':>7}{'exc.':>5}{'NaN':>5}{'range':>9}{'speed':>9}"
        f"{'accel':>9}{'worst KKT':>11}{'checked':>8}{'worst gap':>11}{'yields':>7}"
        f"{'at range':>9}{'relaxed':>8}{'cart.':>9}{'chatter':>8}{'s':>7}  verdict"
    )
    lines = [head, "-" * len(head)]
    for r in reports:
        verdict = "ok" if r.ok else f"FAILED ({r.first_problem})"
        lines.append(
            f"{r.scene:<7}{r.backend:<18}{r.mode:<6}{r.ticks:>9}{r.qp_ticks:>9}"
            f"{r.rescued:>8}{r.fallbacks:>7}{r.inaccurate:>7}{r.exceptions:>5}"
            f"{r.non_finite:>5}{r.worst_range:>9.1e}{r.worst_speed:>9.1e}"
            f"{r.worst_accel:>9.1e}{r.worst_kkt:>11.1e}{r.verified:>8}{r.worst_gap:>11.1e}"
            f"{r.yields:>7}{r.range_ticks:>9}{r.relaxed:>8}{r.worst_cartesian:>9.1e}"
            f"{r.counts.get('chatter', 0):>8}{r.seconds:>7.1f}  {verdict}"
        )
    return "\n".join(lines)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=int, default=20000, help="ticks per case (default 2e4)")
    p.add_argument("--scenes", nargs="+", default=["ur5e", "panda"], help="scene names")
    p.add_argument(
        "--backends",
        nargs="+",
        default=None,
        help="QP backends (default: daqp, osqp, proxqp, quadprog, clarabel where installed)",
    )
    p.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--scenario", default="jumps", choices=SCENARIOS)
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


DEFAULT_BACKENDS = ("daqp", "osqp", "proxqp", "quadprog", "clarabel")


def main(args: argparse.Namespace) -> int:
    """Run the soak; exit 1 on any violation, NaN, exception or unchecked answer."""
    from ..exceptions import InvalidValueError, UnknownBackendError, UnknownSceneError

    if args.ticks < 1:
        raise InvalidValueError(f"--ticks must be >= 1, got {args.ticks}")
    for scene in args.scenes:
        if scene not in scenes.names():
            raise UnknownSceneError("scene", scene, scenes.names())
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
    reports = _run_all(todo, args.ticks, args.seed, not args.no_progress, args.scenario)
    print(format_table(reports))
    failed = [r for r in reports if not r.ok]
    if failed:
        print(f"FAILED: {len(failed)} of {len(reports)} cases")
        return 1
    print(f"all {len(reports)} cases held: 0 violations > {TOL:g}, 0 NaN, 0 exceptions")
    return 0


def _run_all(
    todo: Sequence[tuple[str, str, str]], ticks: int, seed: int, progress: bool, scenario: str
) -> list[Report]:
    from tqdm import tqdm

    bar = tqdm(total=len(todo) * ticks, unit="tick", unit_scale=True, disable=not progress)
    reports = []
    try:
        for scene, backend, mode in todo:
            bar.set_description(f"{scene} {backend} {mode}")
            reports.append(run_case(scene, backend, mode, ticks, seed, bar.update, scenario))
            # Each case's row as soon as it is done: a long run stopped early keeps them.
            bar.write(format_table(reports[-1:]).splitlines()[-1])
    finally:
        bar.close()
    return reports
