"""`qpik bench` runs, measures, and fails on what must not happen (never on timings)."""

import subprocess
import sys

import numpy as np

from qpik.experiments import bench


def test_bench_smoke_and_checks():
    proc = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "bench", "--ticks", "150", "--check"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    for word in ("ur5e", "panda", "daqp", "osqp", "proxqp", "speed-up", "limits held"):
        assert word in out
    assert "Polishing" not in out and "FAILED" not in out


def test_bench_sides_follow_the_same_scenario():
    """mink and qpik run the same task on the same robot: both track the target."""
    case = bench.run_case("ur5e", "daqp", 400)["sides"]
    for side in case.values():
        assert np.all(side.times > 0)
        T = bench._target(side.center, side.R, 399 * bench.DT)
        err = (
            T[:3, 3]
            - side.cfg.get_transform_frame_to_world("attachment_site", "site").translation()
        )
        assert np.linalg.norm(err) < 5e-3
    # The qpik sides time Controller.step with nothing else attached.
    for impl in ("qpik", "qpik*"):
        ctrl = case[impl].controller
        assert ctrl.ticks == 400 and ctrl.listeners == [] and ctrl.configuration is case[impl].cfg
    # qpik with and without the always-QP path agree (daqp is exact).
    np.testing.assert_allclose(case["qpik"].q, case["qpik*"].q, atol=1e-9)
