"""Reachability maps: the local and Ray engines give identical maps; a killed Ray
worker costs no chunk; a restarted job skips what is done; bad input is refused."""

import os
import signal
from dataclasses import replace

import numpy as np
import pytest

import qpik
from qpik.reachability import engines, job

SMALL = job.Job("ur5e", resolution=0.3, orientations=4, chunk=64, restarts=4)


def _map(out, engine="local", workers=1, tick=lambda: None, description=SMALL):
    todo = job.prepare(out, description)
    engines.run(engine, description, out, todo, workers, None, tick)
    return job.merge(out, description), todo


def _same(a, b):
    for key in ("reachability", "success", "q", "position_error", "voxel", "orientation"):
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    np.testing.assert_array_equal(
        np.nan_to_num(a["best_manipulability"]), np.nan_to_num(b["best_manipulability"])
    )


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    maps, todo = _map(tmp_path_factory.mktemp("local1"))
    assert len(todo) == job.JobPoses(SMALL).chunks > 4
    return maps


def test_the_map_is_sound(reference):
    r = reference
    assert r["centres"].shape[1] == 3 and len(r["reachability"]) == len(r["centres"])
    assert 0.1 < np.mean(r["reachability"] > 0) < 0.9  # some voxels in reach, some not
    ok = r["success"]
    assert np.all(r["position_error"][ok] <= 1e-4) and np.all(r["orientation_error"][ok] <= 1e-3)
    assert np.all(r["best_manipulability"][r["reachability"] > 0] > 0)


def test_two_local_workers_give_the_same_map(reference, tmp_path):
    maps, _ = _map(tmp_path, workers=2)
    _same(maps, reference)


def test_a_restarted_job_skips_the_chunks_done(reference, tmp_path):
    _map(tmp_path)
    for i in (1, 3):
        job.chunk_path(tmp_path, i).unlink()
    maps, todo = _map(tmp_path)
    assert todo == [1, 3]
    _same(maps, reference)
    with pytest.raises(qpik.InvalidValueError, match="another map"):
        job.prepare(tmp_path, replace(SMALL, orientations=8))


@pytest.fixture(scope="module")
def ray_instance():
    ray = pytest.importorskip("ray", reason="ray not installed (pip install 'qpik[dev]')")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_gives_the_local_map_and_survives_a_killed_worker(
    reference, tmp_path, ray_instance, monkeypatch
):
    """Two actors on a local Ray instance; after the first chunk one actor's process is
    killed: Ray restarts it and retries its chunk; every chunk once, the same map."""
    actors = []
    make = engines.ray_actors
    monkeypatch.setattr(engines, "ray_actors", lambda *a: actors.extend(make(*a)) or actors)
    killed = []

    def tick():
        if not killed:
            pid = ray_instance.get(actors[0].pid.remote())
            os.kill(pid, signal.SIGKILL)
            killed.append(pid)

    maps, todo = _map(tmp_path, engine="ray", workers=2, tick=tick)
    assert killed and len(todo) == job.JobPoses(SMALL).chunks
    assert ray_instance.get(actors[0].pid.remote()) != killed[0]  # a new process
    _same(maps, reference)


def test_bad_input_is_refused(tmp_path):
    with pytest.raises(qpik.InvalidValueError, match="resolution"):
        job.prepare(tmp_path / "a", replace(SMALL, resolution=0.0))
    with pytest.raises(qpik.InvalidValueError, match="orientations"):
        job.prepare(tmp_path / "b", replace(SMALL, orientations=0))
    with pytest.raises(qpik.UnknownSceneError):
        job.prepare(tmp_path / "c", replace(SMALL, scene="ur10"))
    with pytest.raises(qpik.UnknownNameError, match="engine"):
        engines.run("spark", SMALL, tmp_path, [], 1)
    with pytest.raises(qpik.InvalidValueError, match="workers"):
        engines.run("local", SMALL, tmp_path, [], 0)
    with pytest.raises(qpik.InvalidValueError, match="no Ray cluster answers"):
        engines.probe("127.0.0.1:1", timeout=0.5)
