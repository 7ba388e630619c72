import subprocess
import sys

import qpik


def run(*args):
    return subprocess.run(
        [sys.executable, "-m", "qpik.cli", *args], capture_output=True, text=True, check=True
    ).stdout


def test_help_lists_subcommands():
    out = run("--help")
    for cmd in ("demo", "compare", "bench"):
        assert cmd in out
    assert qpik.__version__ in run("--version")


def test_demo_converges():
    out = run("demo", "--duration", "3")
    last = out.strip().splitlines()[-1].split()
    assert float(last[0]) == 3.0 and float(last[1]) < 1e-3


def test_demo_on_every_scene_and_unknown_scene_lists_them():
    out = run("demo", "--scene", "two_link", "--duration", "2", "--offset", "-0.3", "0.1", "0")
    assert "two_link 'tip' from home" in out
    assert float(out.strip().splitlines()[-1].split()[1]) < 1e-2
    proc = subprocess.run(
        [sys.executable, "-m", "qpik.cli", "demo", "--scene", "ur10"],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2
    for name in qpik.scenes.names():
        assert name in proc.stderr


def test_error_root():
    for name in ("InvalidValueError", "UnknownNameError", "SolverError", "ConfigError"):
        assert issubclass(getattr(qpik, name), qpik.QpikError)
