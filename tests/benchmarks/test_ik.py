"""``qpik bench ik``: the table, the check lines, the ``--check`` gate, ``--markdown``,
the judge, the peers' adapters, and the CLI wiring beside ``qpik bench``. No timing is
asserted."""

import inspect
import xml.etree.ElementTree as ET

import numpy as np
import pytest

import qpik
from qpik import cli
from qpik.benchmarks import ik as bench_ik
from qpik.benchmarks import ik_peers as peers
from qpik.benchmarks import targets
from qpik.urdf import to_urdf

TOL = peers.Tolerances(bench_ik.POSITION_TOL, bench_ik.ORIENTATION_TOL)


def installed_peers():
    """Every peer as a parameter, those whose package is missing skipped."""
    return [
        pytest.param(n, marks=pytest.mark.skip(reason=peers.unavailable(n)))
        if peers.unavailable(n)
        else n
        for n in peers.PEERS
    ]


@pytest.mark.slow
def test_bench_ik_prints_the_table_and_checks_and_passes_check(capsys):
    argv = ["bench", "ik", "--poses", "5", "--scenes", "ur5e", "--branches", "2", "--check"]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "qpik bench ik:" in out and "5 poses per scene" in out
    assert "success %" in out and "median ms" in out and "qpik/row median" in out
    rows = {line.split()[0] for line in out.splitlines() if line[:1].isalpha()}
    assert {"qpik", "mink"} <= rows and "qpik (NumPy)" in out
    for name, label in (("tracik", "TRAC-IK"), ("rtb", "RTB"), ("placo", "PlaCo")):
        if peers.unavailable(name):
            assert f"peer {name} skipped: " in out
        else:
            assert label in rows
    correct = [line for line in out.splitlines() if line.startswith("check ")]
    correct = [line for line in correct if " (speed): " not in line]
    assert correct[-3:] == [
        "check qpik's claimed successes that fail MuJoCo's FK or the ranges on ur5e = 0: ok",
        "check qpik's success rate on ur5e ≥ 99.9 %: ok",
        "check solve_ik_batch's claimed successes that fail MuJoCo's FK on ur5e = 0: ok",
    ]
    assert "solve_ik_all on 2 ur5e poses (128 attempts" in out
    assert "target" not in out and "met)" not in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--poses", "0"], "argument --poses: must be a whole number >= 1, got '0'"),
        (["--peers", "matlab"], "argument --peers: invalid choice: 'matlab'"),
        (["--scenes", "ur10"], "argument --scenes: invalid choice: 'ur10'"),
        (["--seed", "-1"], "argument --seed: must be a whole number >= 0, got '-1'"),
        (["--branches", "-2"], "argument --branches: must be a whole number >= 0, got '-2'"),
    ],
)
def test_bad_options_are_cli_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["bench", "ik", *argv])
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_bench_without_ik_is_still_the_tick_bench():
    parser = cli.build_parser()
    tick = parser.parse_args(["bench", "--ticks", "3", "--check"])
    assert tick.func.module == ".benchmarks.cli" and tick.ticks == 3 and tick.check
    ik = parser.parse_args(["bench", "ik", "--poses", "7", "--peers"])
    assert ik.func.module == ".benchmarks.ik" and ik.poses == 7 and ik.peers == []
    assert not ik.check


def _bad_qpik(monkeypatch, claimed):
    """qpik's adapter answering a configuration 0.1 rad off the target's."""
    real = peers.QpikSolver.solve

    def solve(self, T, q_start, seed):
        answer = real(self, T, q_start, seed)
        return peers.Answer(answer.q + 0.1, answer.iterations, claimed)

    monkeypatch.setattr(peers.QpikSolver, "solve", solve)


@pytest.mark.parametrize("claimed", [True, False])
def test_check_fails_on_a_wrong_answer_claimed_or_on_the_success_rate(monkeypatch, capsys, claimed):
    _bad_qpik(monkeypatch, claimed)
    argv = ["bench", "ik", "--poses", "2", "--scenes", "ur5e", "--peers", "--branches", "0"]
    assert cli.main(argv) == 0  # reported, not checked
    assert cli.main([*argv, "--check"]) == 1
    checks = [line for line in capsys.readouterr().out.splitlines() if line.startswith("check")]
    rate = "check qpik's success rate on ur5e ≥ 99.9 %: FAILED (0.0)"
    i = checks.index(rate)
    wrong = "check qpik's claimed successes that fail MuJoCo's FK or the ranges on ur5e = 0: "
    if claimed:
        assert checks[i - 1].startswith(wrong + "FAILED (2, ur5e, first: pose 0, ")
    else:
        assert checks[i - 1] == wrong + "ok"
    # The speed checks follow, printed, never gating --check.
    assert checks[i + 1].startswith("check qpik's median solve on ur5e ≤ 1 ms (speed): ")
    assert checks[i + 2].startswith("check qpik's 95th-percentile solve on ur5e ≤ 3 ms (speed): ")


def test_markdown_writes_the_header_and_a_table_per_scene(tmp_path, capsys):
    out_file = tmp_path / "ik.md"
    argv = ["bench", "ik", "--poses", "3", "--scenes", "ur5e", "panda", "--peers", "mink"]
    assert cli.main([*argv, "--branches", "0", "--markdown", str(out_file)]) == 0
    out = capsys.readouterr().out
    text = out_file.read_text()
    assert text.startswith("- **Host**: ")
    command = "- **Command**: `qpik bench ik --poses 3 --scenes ur5e panda --seed 0 --peers mink "
    assert command in text
    assert "\n- **Commit**: " in text and "- **Date**: " in text
    versions = next(line for line in text.splitlines() if line.startswith("- **Versions**"))
    assert "mink " in versions and "peers" not in versions  # mink is a core dependency
    for scene in ("ur5e", "panda"):
        assert f"**{scene}**\n\n| solver | success % | median ms |" in text
    rows = [line.split(" | ")[0] for line in text.splitlines() if line.startswith("| ")]
    assert rows.count("| qpik") == 2 and rows.count("| mink loop") == 2
    for line in out.splitlines():
        if line.startswith("check "):
            assert f"- {line}" in text
    assert out.splitlines()[-1] == f"Markdown written to {out_file}"


def test_markdown_names_each_peer_used_and_the_ones_not_installed(tmp_path, monkeypatch):
    from qpik.benchmarks import report

    real = peers.unavailable
    monkeypatch.setattr(peers, "unavailable", lambda n: "missing" if n == "rtb" else real(n))
    monkeypatch.setattr(bench_ik, "run_scene", lambda *a, **k: {"qpik": _runs()})
    out_file = tmp_path / "ik.md"
    argv = ["bench", "ik", "--poses", "1", "--scenes", "ur5e", "--branches", "0"]
    assert cli.main([*argv, "--peers", "rtb", "placo", "--markdown", str(out_file)]) == 0
    text = out_file.read_text()
    assert "roboticstoolbox-python not run" in text and "Peer rtb skipped: missing." in text
    placo = report.version("placo")
    assert (f"placo {placo}" if placo else "placo not run") in text


def _runs():
    r = bench_ik.Runs()
    r.add(1e-4, peers.Answer(np.zeros(6), 3, True), True, (0.0, 0.0))
    return r


def _target(scene, seed=3):
    T, _, _ = targets.poses(scene, 1, seed)[0]
    model = qpik.scenes.load(scene)
    q_target = qpik.sampling.random_configuration(model, np.random.default_rng(seed))
    return model, T, q_target


def fk(judge, q):
    """The site's pose (4×4) at ``q``, by the judge's MuJoCo data."""
    judge(q, np.eye(4))
    T = np.eye(4)
    T[:3, :3] = judge.data.site_xmat[judge.site].reshape(3, 3)
    T[:3, 3] = judge.data.site_xpos[judge.site]
    return T


@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_judge_wants_mujoco_fk_within_tolerances_and_inside_the_ranges(scene):
    model, T, q = _target(scene)  # T is the FK of q (the first draw of the same seed)
    judge = bench_ik.Judge(model, qpik.scenes.facts(scene).tool_frame)
    ok, (ep, er) = judge(q, T)
    assert ok and ep < 1e-12 and er < 1e-7
    assert judge(None, T)[0] is False
    assert judge(q[:-1], T)[0] is False
    for bound, step in ((1, 1e-9), (0, -1e-9)):  # a hair outside a range: refused
        outside = q.copy()
        outside[0] = model.jnt_range[0, bound] + step
        T_outside = fk(judge, outside)
        assert max(judge(outside, T_outside)[1]) < 1e-12  # at its own FK
        assert judge(outside, T_outside)[0] is False
    off = q.copy()
    off[-2] += 2e-3  # the wrist: orientation (and position) off by ~2e-3
    assert judge(off, T)[0] is False


@pytest.mark.parametrize("name", ["qpik", *installed_peers()])
@pytest.mark.parametrize("scene", ["ur5e", "panda"])
def test_each_adapter_solves_from_near_the_answer(name, scene):
    """Same target convention for every solver (pose, quaternion order, joint order):
    started 0.05 rad from a solution, each converges, by the bench's own judge. TRAC-IK
    gets a budget of a minute, not its 5 ms: a loaded machine must not fail the test."""
    model, T, q = _target(scene)
    site = qpik.scenes.facts(scene).tool_frame
    solver = peers.make(name, model, site, TOL, tracik_timeout_s=60.0)
    lo, hi = model.jnt_range.T
    start = np.clip(q + 0.05 * np.random.default_rng(1).choice([-1, 1], model.nq), lo, hi)
    answer = solver.solve(T, start, 0)
    ok, errors = bench_ik.Judge(model, site)(answer.q, T)
    assert ok, (answer, errors)
    assert answer.claimed


def test_mink_loop_budget_is_qpiks_default():
    params = inspect.signature(qpik.solve_ik).parameters
    assert params["max_iterations"].default == peers.MAX_ITERATIONS
    assert params["restarts"].default == peers.RESTARTS


def test_pose_errors_are_distance_and_angle():
    model = qpik.scenes.load("ur5e")
    site = qpik.scenes.facts("ur5e").tool_frame
    judge = bench_ik.Judge(model, site)
    q = model.key_qpos[0]
    R = fk(judge, q)[:3, :3]
    for angle in (0.0, 1e-6, 0.3, np.pi - 1e-6):
        c, s = np.cos(angle), np.sin(angle)
        T = np.eye(4)
        T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ R
        T[:3, 3] = judge.data.site_xpos[judge.site] + [0.0, 0.3, 0.4]
        ep, er = peers.pose_errors(judge.data, judge.site, T)
        assert ep == pytest.approx(0.5, abs=1e-15)
        assert er == pytest.approx(angle, abs=1e-12)


def test_tracik_limits_are_float32_numbers_inside_the_ranges():
    model = qpik.scenes.load("panda")
    text = peers.float32_limits_inside(to_urdf(model, "tcp"))
    limits = [e for e in ET.fromstring(text).iter("limit")]
    assert len(limits) == model.njnt
    for limit, (lo, hi) in zip(limits, model.jnt_range):
        for value, inside in ((float(limit.get("lower")), lo), (float(limit.get("upper")), hi)):
            assert float(np.float32(value)) == value
            assert abs(value - inside) <= 2.5e-7
        assert lo <= float(limit.get("lower")) and float(limit.get("upper")) <= hi


def test_the_batch_table_times_solve_ik_batch_beside_the_loops(monkeypatch, capsys):
    from qpik.benchmarks import ik_batch

    argv = ["bench", "ik", "--poses", "4", "--scenes", "ur5e", "--peers", "--branches", "0"]
    assert cli.main([*argv, "--check"]) == 0
    lines = capsys.readouterr().out.splitlines()
    i = lines.index("ur5e: solve_ik_batch on the 4 poses, beside one-at-a-time loops")
    batch, loop = lines[i + 1].split(), lines[i + 2].split()
    assert batch[0] == "solve_ik_batch" and batch[1] == "100.0" and batch[-1] == "1.00"
    assert loop[:2] == ["solve_ik", "loop"] and float(loop[-1]) == pytest.approx(
        float(loop[-2]) / float(batch[-2]), rel=0.05
    )  # the loop's time a pose over the batch's (both rounded in print)
    assert "check solve_ik_batch's claimed successes that fail MuJoCo's FK on ur5e = 0: ok" in lines
    assert not any("fastest C++ peer" in line for line in lines)  # no C++ peer asked

    real = ik_batch.solve_ik_batch  # a batch claiming answers 0.1 rad off: refused

    def off(*args, **kwargs):
        r = real(*args, **kwargs)
        r.q[:] = r.q + 0.1
        return r

    monkeypatch.setattr(ik_batch, "solve_ik_batch", off)
    assert cli.main([*argv, "--check"]) == 1
    out = capsys.readouterr().out
    wrong = "check solve_ik_batch's claimed successes that fail MuJoCo's FK on ur5e = 0: FAILED (4"
    assert wrong in out
