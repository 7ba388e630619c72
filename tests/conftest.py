import numpy as np
import pytest

import qpik
from qpik.sampling import random_configuration

SCENES = ("two_link", "ur5e", "panda")
SITE = {name: qpik.scenes.facts(name).tool_frame for name in SCENES}


@pytest.fixture(scope="session")
def models():
    return {name: qpik.scenes.load(name) for name in SCENES}


def random_q(model, rng, shrink=0.9):
    """A random configuration (nq,) inside the ranges shrunk to ``shrink`` of their width
    (for the shipped scenes, the same draw as ``mid + half·rng.uniform(-1, 1, nq)``)."""
    return random_configuration(model, rng, shrink)


def site_pose(cfg, site):
    T = cfg.get_transform_frame_to_world(site, "site").as_matrix()
    return T


def pose_matrix(p, R=None):
    T = np.eye(4)
    T[:3, 3] = p
    if R is not None:
        T[:3, :3] = R
    return T


def random_rotation(rng):
    """A uniformly random rotation (mink.SO3) drawn from ``rng`` (deterministic)."""
    import mink

    q = rng.normal(size=4)
    return mink.SO3(wxyz=q / np.linalg.norm(q))


def random_pose(rng, scale=1.0):
    """A random mink.SE3: uniform rotation, normal translation (m)."""
    import mink

    return mink.SE3.from_rotation_and_translation(random_rotation(rng), scale * rng.normal(size=3))
