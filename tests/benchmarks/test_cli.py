"""`qpik bench` runs, measures, and fails on what must not happen (never on timings)."""

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

import qpik
from qpik import cli
from qpik.benchmarks import cli as bench
from qpik.benchmarks.report import Checks

from helpers import needs


@pytest.mark.slow
def test_bench_smoke_and_checks():
    proc = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "bench", "--ticks", "150", "--check"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    for word in ("ur5e", "panda", "daqp", "osqp", "proxqp", "speed-up"):
        assert word in out
    lines = [line for line in out.splitlines() if line.startswith("check ")]
    checks = [line for line in lines if " (speed): " not in line]
    assert len(checks) == 7 and all(line.endswith(": ok") for line in checks)  # + the path's
    assert len(lines) == 10  # and three speed checks, printed (timings: not asserted)
    assert f"check {bench.LIMIT_CHECK} ≤ 1e-09 rad or rad/s: ok" in checks
    for column in ("worst KKT", "rescued qpik/qpik*", "qpik/PlaCo", "NumPy/mink"):
        assert column in out
    assert "with an empty numba cache" in out
    assert "Polishing" not in out and all("FAILED" not in line for line in checks)
    assert "target" not in out and "met)" not in out


def test_bench_sides_follow_the_same_scenario():
    """mink and qpik run the same task on the same robot: both track the target."""
    case = bench.run_case("ur5e", "daqp", 400)["sides"]
    facts = qpik.scenes.facts("ur5e")
    for side in case.values():
        assert np.all(side.times > 0)
        T = bench.moving_target(side.center, side.R, 399 * bench.DT)
        tool = side.cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type)
        assert np.linalg.norm(T[:3, 3] - tool.translation()) < 5e-3
    # The qpik sides time Controller.step with nothing else attached.
    for impl in ("qpik", "qpik*"):
        ctrl = case[impl].controller
        assert ctrl.ticks == 400 and ctrl.listeners == [] and ctrl.configuration is case[impl].cfg
    # qpik with and without the always-QP path agree (daqp is exact).
    np.testing.assert_allclose(case["qpik"].q, case["qpik*"].q, atol=1e-9)
    # Every tick of qpik* is a checked QP answer; none needed a rescue.
    assert case["qpik*"].qp_ticks == 400 and 0.0 < case["qpik*"].kkt_max < 1e-9
    assert case["qpik"].rescued == case["qpik*"].rescued == 0


# -- backend names ---------------------------------------------------------------------


@pytest.mark.parametrize("name", ["qpsolvers:gurobi", "closed_form", "OSQP"])
def test_unknown_backend_is_a_cli_error_listing_the_valid_names(name, capsys):
    with pytest.raises(SystemExit) as exc:  # a usage error, as argparse's own
        cli.main(["bench", "--ticks", "1", "--backends", "daqp", name])
    assert exc.value.code == 2
    captured = capsys.readouterr()
    assert captured.out == ""  # checked before anything runs
    assert captured.err.startswith("usage: qpik bench")
    assert f"qpik bench: error: unknown bench backend {name!r}" in captured.err
    valid = captured.err.split("valid choices: ", 1)[1]
    assert "'qpsolvers:osqp'" in valid and "'closed_form'" not in valid


def test_backend_names_keep_their_order_after_the_reference():
    with pytest.raises(qpik.UnknownBackendError) as err:
        bench.checked_backends(["gurobi"])
    assert "daqp" in err.value.valid and "closed_form" not in err.value.valid
    assert bench.checked_backends(["osqp", "daqp", "osqp", "qpsolvers:osqp"]) == [
        "daqp",
        "osqp",
        "qpsolvers:osqp",
    ]


@pytest.mark.filterwarnings("ignore:Converted matrix")
@pytest.mark.filterwarnings("ignore:The default value of raise_error")  # osqp via mink
def test_a_qpsolvers_name_gives_mink_the_plain_solver_name():
    sides = bench.run_case("ur5e", "qpsolvers:osqp", 40)["sides"]
    assert sides["mink"].mink_solver == "osqp" and sides["mink"].failures == 0
    assert sides["qpik*"].solver.backend == "qpsolvers:osqp"


def test_rescued_ticks_are_daqp_answers_for_a_failed_backend():
    def sol(backend, reason="", status="optimal"):
        return SimpleNamespace(backend=backend, reason=reason, status=status)

    assert not bench.rescued(sol("closed_form"), "osqp")
    assert not bench.rescued(sol("osqp"), "osqp")
    assert not bench.rescued(sol("osqp", "max iterations", "inaccurate"), "osqp")
    assert bench.rescued(sol("daqp", "osqp: not in the box"), "osqp")
    assert not bench.rescued(sol("daqp"), "daqp")
    assert bench.rescued(sol("daqp", "daqp: KKT residual 1e-3"), "daqp")  # a cold daqp


# -- what --check holds ----------------------------------------------------------------


def fake_sides(kind, q_shift=0.0, v_scale=0.0):
    """Sides at the UR5e's home for 5 ticks; qpik's trajectory moved by ``q_shift``
    rad and its speed at ``v_scale`` times the speed limits."""
    model = qpik.scenes.load("ur5e")
    home = model.key_qpos[model.key(qpik.scenes.facts("ur5e").home_keyframe).id]
    vmax = qpik.scenes.velocity_limits(model)

    def side(shift, scale):
        return SimpleNamespace(
            model=model,
            kind=kind,
            times=np.ones(5),
            q=np.tile(home + shift, (5, 1)),
            v=np.tile(scale * vmax, (5, 1)),
            kkt_max=1e-12,
            rescued=0,
            qp_ticks=5,
            failures=0,
        )

    ref = (np.tile(home, (5, 1)), np.tile(home, (5, 1)))
    sides = {"mink": side(0.0, 0.0), "qpik": side(q_shift, v_scale), "qpik*": side(0.0, 0.0)}
    return sides, ref


@pytest.mark.parametrize(
    "backend",
    [
        pytest.param("quadprog", marks=needs("quadprog"), id="exact"),
        pytest.param("osqp", id="approximate"),
    ],
)
def test_reach_trajectories_are_reported_not_checked(backend, capsys):
    checks = Checks()
    sides, ref = fake_sides("reach", q_shift=6.7e-3)
    bench._case_row("panda-reach", backend, sides, ref, checks)
    assert not checks.failed and "6.7e-03" in capsys.readouterr().out
    sides, ref = fake_sides("", q_shift=6.7e-3)
    bench._case_row("ur5e", backend, sides, ref, checks)
    (failed,) = checks.failed
    kind = "exact" if backend == "quadprog" else "approximate"
    tol = "1e-06" if backend == "quadprog" else "0.0001"
    assert failed.line() == (
        f"check |q − q_daqp| of the circle trajectories, {kind} solvers ≤ {tol} rad: "
        f"FAILED (0.0067, ur5e/{backend})"
    )


@pytest.mark.parametrize("kind", ["", "reach"])
def test_check_fails_on_any_limit_violation(kind):
    checks = Checks()
    sides, ref = fake_sides(kind, v_scale=1.0)
    bench._case_row("ur5e", "daqp", sides, ref, checks)
    assert not checks.failed
    sides, ref = fake_sides(kind, v_scale=1.0 + 1e-8)
    bench._case_row("ur5e", "daqp", sides, ref, checks)
    (failed,) = checks.failed
    assert failed.label == bench.LIMIT_CHECK and failed.where == "ur5e/daqp/qpik"
    assert failed.line().endswith(": FAILED (3.1e-08, ur5e/daqp/qpik)")  # 1e-8 × 3.14 rad/s


# -- the tick beside its fastest peers -------------------------------------------------


def test_the_peer_sides_run_the_same_scenario():
    """qpik's NumPy reference follows the compiled tick's trajectory; PlaCo tracks the
    same target within the same limits."""
    sides = bench.run_case("ur5e", "daqp", 300, peers=True)["sides"]
    ref = sides[bench.REFERENCE_IMPL]
    assert ref.solver.path.startswith("reference: ")
    assert (sides["qpik"].solver.path == "compiled") is qpik.compiled.enabled()
    np.testing.assert_allclose(sides["qpik"].q, ref.q, rtol=0, atol=bench.PATH_TOL)
    assert max(bench.limits_violation(ref.model, ref.q, ref.v)) <= bench.LIMIT_TOL
    if bench.placo_missing() is not None:
        pytest.skip(bench.placo_missing())
    placo = sides["placo"]
    assert np.all(placo.times > 0) and placo.failures == 0
    assert max(bench.limits_violation(placo.model, placo.q, placo.v)) <= bench.LIMIT_TOL
    cfg = qpik.Configuration(placo.model, placo.q[-1])  # MuJoCo's FK at PlaCo's joints
    facts = qpik.scenes.facts("ur5e")
    tool = cfg.get_transform_frame_to_world(facts.tool_frame, facts.tool_frame_type)
    T = bench.moving_target(placo.T0[:3, 3], placo.T0[:3, :3], 299 * bench.DT)
    assert np.linalg.norm(T[:3, 3] - tool.translation()) < 5e-3


@pytest.mark.parametrize("kind", ["", "reach"])
def test_the_peer_table_checks_the_reference_path(kind, monkeypatch, capsys):
    monkeypatch.setattr(bench, "compile_times", lambda: (9.5, 0.25))
    sides, _ = fake_sides(kind)
    sides[bench.REFERENCE_IMPL] = fake_sides(kind, q_shift=1e-7)[0]["qpik"]
    checks = Checks()
    bench._peer_table({"ur5e": sides}, checks)
    out = capsys.readouterr().out
    assert "1.0e-07" in out and "9.5 s" in out and "0.25 s" in out
    assert [c.line() for c in checks.failed] == (
        [] if kind else [f"check {bench.COMPILED_PATH_CHECK} ≤ 1e-09 rad: FAILED (1e-07, ur5e)"]
    )
    sides[bench.REFERENCE_IMPL] = fake_sides(kind, v_scale=1.0 + 1e-8)[0]["qpik"]
    checks = Checks()
    bench._peer_table({"ur5e": sides}, checks)
    (failed,) = checks.failed
    assert failed.label == bench.LIMIT_CHECK and failed.where == "ur5e/qpik (NumPy)"
    checks = Checks()
    bench._peer_table({}, checks)
    assert checks.items == {}


# -- --markdown ------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore:The default value of raise_error")  # osqp via mink
def test_markdown_writes_the_header_the_tables_and_the_checks(tmp_path, monkeypatch, capsys):
    """A tiny run: the console output as without the option, and the file holds the
    run's header, its three tables (one row per case × backend) and its checks."""
    monkeypatch.setattr(bench, "compile_times", lambda: (9.5, 0.25))  # no fresh processes
    out_file = tmp_path / "tables" / "tick.md"
    argv = ["bench", "--ticks", "20", "--scenes", "ur5e", "--backends", "daqp", "osqp"]
    assert cli.main([*argv, "--markdown", str(out_file), "--check"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[-1] == f"Markdown written to {out_file}"
    text = out_file.read_text()
    head = text.split("\n\n", 1)[0].splitlines()
    assert [line.split("**")[1] for line in head] == [
        "Host",
        "Python",
        "Versions",
        "Commit",
        "Date",
        "Command",
    ]
    assert "cores" in head[0]
    for dist in ("qpik", "numpy", "mujoco", "numba", "mink"):
        assert f"{dist} " in head[2]
    assert ("placo not run" in head[2]) is (bench.placo_missing() is not None)
    assert head[5] == (
        "- **Command**: `qpik bench --ticks 20 --scenes ur5e --backends daqp osqp --check "
        f"--markdown {out_file}`"
    )
    rows = [line for line in text.splitlines() if line.startswith("| ur5e |")]
    assert len(rows) == 4  # two backends, one peer row, one path row
    assert rows[0].startswith("| ur5e | daqp | ") and rows[1].startswith("| ur5e | osqp | ")
    assert rows[3].endswith(" | 0.0e+00 |")  # the path: the per-call ticks, float for float
    assert "**A case's whole run as one follow_path call (daqp): mean µs per tick**" in text
    assert "| daqp | " in text and "| osqp | " in text  # the replay table
    assert "qpik\\* med / p95" in text  # a Markdown-escaped header cell
    assert "first Solver in a new process takes 9.5 s" in text
    checks = [line for line in out.splitlines() if line.startswith("check ")]
    assert len(checks) == 9  # seven correctness checks, two speed checks
    assert "check |q_path − q_per-call| of follow_path over each case's run = 0 rad: ok" in checks
    speed = [line for line in checks if "/mink, daqp, circle cases ≤ 0.4 (speed): " in line]
    assert [line.split(" ≤ ")[0] for line in speed] == [
        "check qpik/mink, daqp, circle cases",
        "check qpik (NumPy reference)/mink, daqp, circle cases",
    ]
    for line in checks:
        assert "- " + line.replace("*", "\\*") in text
