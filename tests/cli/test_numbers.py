"""Every number of `qpik demo` and `qpik compare` is checked before anything runs (issue
#13, item 5): a bad value is one line naming the option, exit code 2, no traceback."""

import subprocess
import sys

import numpy as np
import pytest

from qpik.cli import _reachable_offset, _report_ticks, build_parser, number, ticks_for
from qpik.exceptions import InvalidValueError


def qpik_cli(*args, check=False):
    return subprocess.run(
        [sys.executable, "-m", "qpik.cli", *args], capture_output=True, text=True, check=check
    )


@pytest.mark.parametrize(
    "args",
    [
        ("demo", "--dt", "0"),
        ("demo", "--dt", "-1"),
        ("demo", "--duration", "-1"),
        ("demo", "--dt", "nan"),
        ("demo", "--kp", "0"),
        ("demo", "--damping", "-0.1"),
        ("demo", "--offset", "0", "inf", "0"),
        ("demo", "--dt", "2", "--duration", "1"),
        ("compare", "--dt", "0"),
        ("compare", "--duration", "-1"),
        ("compare", "--duration", "0.001"),
        ("compare", "--kp", "-2"),
        ("compare", "--vmax", "0"),
        ("compare", "--w0", "0"),
        ("compare", "--margin", "nan"),
        ("compare", "--target", "1", "x", "0"),
    ],
)
def test_bad_numbers_end_in_one_line_and_exit_2(args, tmp_path):
    if args[0] == "compare":
        args = (*args, "--out", str(tmp_path / "out"))
    proc = qpik_cli(*args)
    assert proc.returncode == 2, proc.stdout
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    option = next(a for a in args[1:] if a.startswith("--"))
    assert option.lstrip("-") in proc.stderr or "duration" in proc.stderr
    assert not (tmp_path / "out").exists()


def test_number_type_accepts_and_refuses():
    positive = number(0, strict=True, unit="s")
    assert positive("0.25") == 0.25
    for bad in ("0", "-1", "nan", "inf", "x"):
        with pytest.raises(Exception, match="number"):
            positive(bad)
    assert number(0)("0") == 0.0 and number()("-3") == -3.0


def test_ticks_for_refuses_a_period_longer_than_the_run():
    assert ticks_for(3.0, 0.002) == 1500 and ticks_for(0.0, 0.1) == 0
    with pytest.raises(InvalidValueError, match="dt"):
        ticks_for(1.0, 2.0)


@pytest.mark.parametrize("dt", [0.002, 0.003, 0.3, 0.25, 0.7])
def test_demo_reports_once_a_second_for_any_dt(dt):
    ticks = round(3.0 / dt)
    times = sorted(k * dt for k in _report_ticks(ticks, dt))
    whole = [s for s in range(4) if s <= ticks * dt + 1e-9]
    # one line at the first tick at or after each whole second, and the last tick
    for s in whole:
        assert any(s - 1e-9 <= t < s + dt for t in times), (s, times)
    assert times[-1] == pytest.approx(ticks * dt)
    assert len(times) <= len(whole) + 1


def test_demo_with_a_long_period_prints_one_line_a_second():
    out = qpik_cli("demo", "--dt", "0.3", "--duration", "3", check=True).stdout
    times = [float(line.split()[0]) for line in out.strip().splitlines()[2:]]
    assert times == [0.0, 1.2, 2.1, 3.0]


def test_planar_arm_demo_drops_the_step_it_cannot_make_and_says_so():
    out = qpik_cli("demo", "--scene", "two_link", "--duration", "4", check=True).stdout
    assert "cannot move along" in out and "dropped" in out
    assert float(out.strip().splitlines()[-1].split()[1]) < 1e-3  # converges, no stall


def test_reachable_offset_keeps_a_full_rank_arm_unchanged():
    import qpik

    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    offset = np.array([0.1, 0.1, -0.1])
    np.testing.assert_array_equal(_reachable_offset(cfg, "attachment_site", offset), offset)


def test_parser_defaults_pass_their_own_checks():
    parser = build_parser()
    for cmd in ("demo", "compare"):
        args = parser.parse_args([cmd])
        assert args.dt > 0 and args.duration > 0
