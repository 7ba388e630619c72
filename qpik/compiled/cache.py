"""numba's disk cache of the compiled path, stamped by the sources it is compiled from.

numba checks a cached function against its own source file only, while a kernel's
cached code also holds what it inlined from other files — the rows, the solves, the
table layouts, the C functions' indices, constants of the reference. So the compiled
functions of this package are cached with a stamp that is also a digest of every
file they are compiled from (:data:`SOURCES`): a change to any of them compiles every
kernel afresh instead of loading code built from the old one. Importing this module
installs the stamp (every compiled module imports it before it defines a function);
where numba's cache classes differ from those known here, numba's own stamps stay.
"""

from __future__ import annotations

import hashlib
import os
from typing import Any

from numba.core import caching

_HERE = os.path.dirname(os.path.abspath(__file__))
_PACKAGE = os.path.dirname(_HERE)
SOURCES = (
    *sorted(os.path.join(_HERE, n) for n in os.listdir(_HERE) if n.endswith(".py")),
    os.path.join(_PACKAGE, "so3.py"),
    os.path.join(_PACKAGE, "backends", "closed_form.py"),
    os.path.join(_PACKAGE, "backends", "base.py"),
    os.path.join(_PACKAGE, "sampling.py"),
    os.path.join(_PACKAGE, "pose.py"),
    os.path.join(_PACKAGE, "optimality.py"),
)
"""The files the compiled functions are built from (this package, the rotation error,
the constants of the reference's closed form and checks, of the keyed streams, of the
pose check and of the KKT residual)."""


def digest(paths: tuple[str, ...] = SOURCES) -> str:
    """A digest of the files' names and contents."""
    h = hashlib.sha256()
    for path in paths:
        h.update(os.path.basename(path).encode())
        with open(path, "rb") as f:
            h.update(f.read())
    return h.hexdigest()[:16]


DIGEST = digest()


def _stamped(base: Any) -> Any:
    """``base``, a numba cache locator, for this package's functions only, its stamp
    extended by :data:`DIGEST`."""

    class Stamped(base):  # type: ignore[misc, valid-type]
        qpik_stamped = True

        @classmethod
        def from_function(cls, py_func, py_file):  # type: ignore[no-untyped-def]
            if os.path.dirname(os.path.abspath(py_file)) != _HERE:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self):  # type: ignore[no-untyped-def]
            return super().get_source_stamp(), DIGEST

    Stamped.__name__ = Stamped.__qualname__ = f"Stamped{base.__name__.lstrip('_')}"
    return Stamped


def install() -> bool:
    """Put the stamped locators first in numba's list (once); False where numba's cache
    classes are not the known ones."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl", None)
    names = ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator")
    bases = [getattr(caching, n, None) or getattr(caching, f"_{n}", None) for n in names]
    classes = getattr(impl, "_locator_classes", None)
    if not isinstance(classes, list) or any(b is None for b in bases):
        return False
    if not any(getattr(c, "qpik_stamped", False) for c in classes):
        classes[:0] = [_stamped(b) for b in bases]
    return True


INSTALLED = install()
