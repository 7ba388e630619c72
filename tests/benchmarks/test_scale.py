"""`qpik bench scale` runs end to end on small sizes and passes its own --check (batch
IK's claimed successes hold by MuJoCo's FK, the engines give the same map); its
timings are printed, never asserted."""

import re

import pytest

from qpik import cli


@pytest.mark.slow
def test_bench_scale_runs_and_passes_its_check(capsys):
    argv = ["bench", "scale", "--robots", "4", "--poses", "6", "--repeats", "1", "--check"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.startswith("qpik bench scale: ")
    for line in ("lockstep, ur5e, N=4, µs per robot-tick", "tiny damping, ur5e, 4 tick problems: "):
        assert line in out
    rows = {line.split()[0] + " " + line.split()[1] for line in out.splitlines()[2:5]}
    assert {"near targets", "limits binding"} <= rows
    assert not re.search(r"targets? (met|missed)|met\)", out)  # figures, never verdicts
    assert "small fleets, ur5e, near targets, µs per call" in out
    sizes = [line.split()[0] for line in out.splitlines() if re.match(r"\s+\d+\s+\d", line)]
    assert sizes == ["1", "4", "16", "64"]
    assert re.search(r"one member, its task's own target: BatchSolver.solve [\d.]+ µs, "
                     r"Solver.solve [\d.]+ µs \([\d.]+x\)", out)  # fmt: skip
    for scene in ("ur5e", "panda"):
        assert f"batch IK, {scene}, 6 poses: " in out
    assert "on its NumPy reference" in out
    assert "maps identical: True" in out
    assert out.splitlines()[-3:] == [
        "check batch-IK successes refuted by MuJoCo's FK on ur5e = 0: ok",
        "check batch-IK successes refuted by MuJoCo's FK on panda = 0: ok",
        "check reachability maps that differ from the local engine's on one worker = 0: ok",
    ]
