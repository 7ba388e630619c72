"""The compiled functions' disk cache is stamped by every source they are built from."""

from __future__ import annotations

import pytest

import qpik

pytestmark = pytest.mark.skipif(not qpik.compiled.enabled(), reason="the compiled path is off")


def test_every_kernel_is_cached_with_the_package_stamp():
    from qpik.compiled import cache, ik, integrate, kernel, rows, servo, solve

    assert cache.INSTALLED
    for fn in (kernel.kernel, rows.frame_rows, solve.box_qp, integrate.integrate,
               servo.run_period, ik.attempt, ik.member_attempt):  # fmt: skip
        locator = fn._cache._impl.locator
        assert getattr(locator, "qpik_stamped", False), fn
        assert locator.get_source_stamp()[1] == cache.DIGEST


def test_the_stamp_changes_with_any_source(tmp_path):
    from qpik.compiled import cache

    files = []
    for name, text in (("rows.py", "A = 1\n"), ("tick.py", "B = 2\n")):
        path = tmp_path / name
        path.write_text(text)
        files.append(str(path))
    before = cache.digest(tuple(files))
    (tmp_path / "rows.py").write_text("A = 2\n")  # a callee's change, the caller's file as it was
    assert cache.digest(tuple(files)) != before
    assert {"rows.py", "tick.py", "so3.py", "closed_form.py"} <= {
        p.rsplit("/", 1)[-1] for p in cache.SOURCES
    }
