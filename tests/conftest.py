"""Fixtures shared by every test folder (helpers live in ``helpers.py``)."""

import pytest

import qpik

from helpers import SCENES


@pytest.fixture
def reference(monkeypatch):
    """Solvers, plants and searches made under this fixture run the NumPy reference
    (``QPIK_PURE=1``): for tests of the reference's own steps (its backend calls, its
    skip policy, the search loop's iterations)."""
    monkeypatch.setenv("QPIK_PURE", "1")


@pytest.fixture(scope="session")
def models():
    """The shipped arms by name, loaded once per session."""
    return {name: qpik.scenes.load(name) for name in SCENES}


@pytest.fixture
def ur5e():
    """The UR5e at home with a FrameTask on its tool site holding the current pose."""
    model = qpik.scenes.load("ur5e")
    cfg = qpik.Configuration.from_keyframe(model, "home")
    task = qpik.FrameTask("attachment_site", model=model)
    task.set_target_from_configuration(cfg)
    return model, cfg, task
