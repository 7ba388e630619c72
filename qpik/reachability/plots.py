"""Slice plots of a reachability map (PNG, headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

SLICES = 4
"""Horizontal slices drawn, evenly spaced over the heights where some voxel is reached."""


def slice_plot(maps: dict[str, np.ndarray], path: Path, title: str) -> Path:
    """The fraction of orientations reached on :data:`SLICES` horizontal slices of the
    grid (x–y at fixed z, m), written to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, r = maps["centres"], maps["reachability"]
    zs = np.unique(np.round(c[r > 0, 2] if (r > 0).any() else c[:, 2], 9))
    picks = zs[np.linspace(0, len(zs) - 1, min(SLICES, len(zs))).round().astype(int)]
    xs, ys = np.unique(np.round(c[:, 0], 9)), np.unique(np.round(c[:, 1], 9))
    fig, axes = plt.subplots(
        1, len(picks), figsize=(3.4 * len(picks), 3.6), squeeze=False, layout="constrained"
    )
    for ax, z in zip(axes[0], picks):
        on = np.isclose(c[:, 2], z)
        img = np.full((len(ys), len(xs)), np.nan)
        img[
            np.searchsorted(ys, np.round(c[on, 1], 9)), np.searchsorted(xs, np.round(c[on, 0], 9))
        ] = r[on]
        im = ax.imshow(
            img,
            origin="lower",
            extent=(xs[0], xs[-1], ys[0], ys[-1]),
            vmin=0,
            vmax=1,
            cmap="viridis",
        )
        ax.set(title=f"z = {z:.2f} m", xlabel="x [m]", ylabel="y [m]")
    fig.colorbar(im, ax=axes[0].tolist(), label="fraction of orientations reached")
    fig.suptitle(title)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
