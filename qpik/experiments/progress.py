"""One progress bar for the long runs (``qpik compare``, ``qpik bench``, ``qpik bench ik``):
a tqdm bar on stderr when stderr is a terminal, silent otherwise (pipes, CI, tests)."""

from __future__ import annotations

import sys

from tqdm import tqdm


def progress_bar(total: int, unit: str, desc: str | None = None) -> tqdm:
    """A bar of ``total`` steps of ``unit`` (``bar.update(n)``, ``bar.close()``); a
    disabled (no-op) bar when stderr is not a terminal."""
    return tqdm(
        total=total,
        unit=unit,
        desc=desc,
        file=sys.stderr,
        leave=False,
        disable=not sys.stderr.isatty(),
    )
