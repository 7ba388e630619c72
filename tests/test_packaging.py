"""What the package promises about itself: the minimum versions are the ones CI's
oldest-dependencies run installs, and the installed package carries its data (the
scenes) and its typing marker. (That the README's Quick start is what CI runs, .ci/run
checks first.)"""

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
