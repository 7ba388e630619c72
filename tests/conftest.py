import numpy as np
import pytest

import qpik

SCENES = ("two_link", "ur5e", "panda")
SITE = {"two_link": "tip", "ur5e": "attachment_site", "panda": "tcp"}


@pytest.fixture(scope="session")
def models():
    return {name: qpik.scenes.load(name) for name in SCENES}


def random_q(model, rng, shrink=0.9):
    lo, hi = model.jnt_range[:, 0], model.jnt_range[:, 1]
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo) * shrink
    return mid + half * rng.uniform(-1, 1, model.nq)


def site_pose(cfg, site):
    T = cfg.get_transform_frame_to_world(site, "site").as_matrix()
    return T


def pose_matrix(p, R=None):
    T = np.eye(4)
    T[:3, 3] = p
    if R is not None:
        T[:3, :3] = R
    return T
