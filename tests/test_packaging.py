"""What the package promises about itself: the README's two commands are the ones CI
runs, the minimum versions are the ones CI's oldest-dependencies run installs, and the
installed package carries its data (the scenes) and its typing marker."""

import re
import sys
from importlib import resources

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

import qpik

from helpers import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:
    import tomli as tomllib

CI = ROOT / ".ci"


def quick_start() -> list[str]:
    """The commands of the README's Quick start block (its first fenced block)."""
    text = (ROOT / "README.md").read_text()
    block = re.search(r"^## Quick start\n.*?^```\w*\n(.*?)^```", text, re.S | re.M)
    assert block, "README.md has no fenced block under '## Quick start'"
    return [line for line in block.group(1).splitlines() if line.strip()]


def ci_commands() -> list[str]:
    """The MAIN_CMD and TEST_CMD that .ci/run declares (single-quoted)."""
    text = (CI / "run").read_text()
    found = [re.search(rf"^{name}='(.*)'$", text, re.M) for name in ("MAIN_CMD", "TEST_CMD")]
    assert all(found), ".ci/run declares no MAIN_CMD='...' or TEST_CMD='...'"
    return [m.group(1) for m in found]


@pytest.mark.skipif(not (CI / "run").is_file(), reason="no .ci/ beside these tests")
def test_the_readme_shows_what_ci_runs():
    assert quick_start() == ci_commands()


def minimums() -> dict[str, Version]:
    """Each core dependency's declared minimum, by name."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    out = {}
    for spec in project["dependencies"]:
        req = Requirement(spec)
        floors = [Version(s.version) for s in req.specifier if s.operator == ">="]
        assert len(floors) == 1, f"{spec}: one '>=' minimum expected"
        out[req.name] = floors[0]
    return out


@pytest.mark.skipif(not (CI / "oldest.txt").is_file(), reason="no .ci/ beside these tests")
def test_the_oldest_pins_are_the_declared_minimums():
    pins = {}
    for line in (CI / "oldest.txt").read_text().splitlines():
        if line.strip() and not line.startswith("#"):
            name, version = line.split("==")
            pins[name.strip()] = Version(version)
    floors = minimums()
    for name in ("mujoco", "mink", "numpy", "daqp", "osqp", "proxsuite", "qpsolvers"):
        assert name in pins, f"{name} is not pinned in .ci/oldest.txt"
    for name, version in pins.items():
        assert floors[name] == version, f"{name}: pyproject says >= {floors[name]}, pin {version}"


def test_the_installed_package_has_its_scenes_and_is_typed():
    package = resources.files(qpik)
    assert package.joinpath("py.typed").is_file()
    assert {"two_link", "ur5e", "panda"} <= set(qpik.scenes.names())
    for name in qpik.scenes.names():  # each from the package's own files
        assert qpik.scenes.load(name).nq > 0
