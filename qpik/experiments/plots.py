"""The plots of ``qpik compare`` (PNG, headless): the end-effector paths in their plane
of motion with the reachable boundary, joint speeds, σ_min, and a one-figure summary."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, cast

import numpy as np

from ..workspace import support_point
from .compare import CONTROLLERS, Scenario, Trajectory

if TYPE_CHECKING:
    import matplotlib.pyplot as plt

COLORS = dict(zip(CONTROLLERS, ["C3", "C0", "C1", "C2", "C4"]))


def plane_axes(results: dict[str, Trajectory], sc: Scenario) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal axes (e1, e2) of the plot plane: e1 along start → target, e2 the
    dominant off-line direction of all paths (else any normal to e1)."""
    e1 = sc.target - sc.x_start
    e1 /= np.linalg.norm(e1)
    dev = np.vstack([tr.x - sc.x_start for tr in results.values()])
    dev = dev - np.outer(dev @ e1, e1)
    if np.linalg.norm(dev) > 1e-9:
        e2 = np.linalg.svd(dev, full_matrices=False)[2][0]
    else:
        e2 = np.cross(e1, [0.0, 0.0, 1.0])
        if np.linalg.norm(e2) < 1e-9:
            e2 = np.cross(e1, [1.0, 0.0, 0.0])
    e2 -= (e2 @ e1) * e1
    e2 /= np.linalg.norm(e2)
    return e1, e2


def boundary_arc(
    sc: Scenario, e1: np.ndarray, e2: np.ndarray, n: int = 41, half_angle: float = 0.3
) -> np.ndarray:
    """Support points of the workspace for ``n`` directions in the plot plane, within
    ``half_angle`` (rad) of the default target's direction (N×3, m)."""
    pts = []
    q = sc.q_start.copy()
    base = sc.direction if sc.direction is not None else e1
    b1 = base - (base @ e2) * e2
    b1 /= np.linalg.norm(b1)
    for ang in np.linspace(-half_angle, half_angle, n):
        d = np.cos(ang) * b1 + np.sin(ang) * e2
        q, p = support_point(sc.model, cast(str, sc.frame), d, q)  # set by prepare()
        pts.append(p)
    return np.array(pts)


class _PathPanel:
    """Draws the paths in the plane (e1, e2) through the start (coordinates in m)."""

    def __init__(self, results: dict[str, Trajectory], sc: Scenario):
        self.results, self.sc = results, sc
        self.e1, self.e2 = plane_axes(results, sc)
        self.arc = boundary_arc(sc, self.e1, self.e2) if sc.direction is not None else None

    def proj(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates of points ``p`` (m): along e1 in m, across (e2) in mm — the
        deviations from the line are millimetres."""
        r = np.atleast_2d(p) - self.sc.x_start
        return r @ self.e1, 1e3 * (r @ self.e2)

    def draw(self, ax: plt.Axes) -> None:
        sc, proj = self.sc, self.proj
        if self.arc is not None:
            ax.plot(*proj(self.arc), color="0.5", lw=1.0, ls="--", label="reachable boundary")
        target = cast("np.ndarray", sc.target)  # set by prepare()
        line = np.vstack([sc.x_start, target])
        ax.plot(*proj(line), color="k", lw=0.8, ls=":", label="straight line")
        same = coinciding(self.results)
        for name, tr in self.results.items():
            ls = "--" if name in same else "-"
            xy = proj(np.vstack([tr.x, tr.x_final]))
            ax.plot(*xy, color=COLORS[name], ls=ls, lw=1.4, label=_label(name, same))
        ax.plot(*proj(target), "k*", ms=10, label="target")
        ax.plot(*proj(sc.x_start), "ko", ms=5)
        ax.set_xlabel("along start→target [m]")
        ax.set_ylabel("across [mm]")
        # Zoom on the paths (not equal aspect: the deviations are millimetres).
        ys = np.concatenate([proj(tr.x)[1] for tr in self.results.values()])
        span = max(float(np.ptp(ys)), 10.0)
        ax.set_ylim(ys.min() - 0.5 * span, ys.max() + 0.5 * span)
        along = proj(line)[0]
        ax.set_xlim(along.min() - 0.05, along.max() + 0.08)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
        ax.set_title(f"{sc.scene}: end-effector path (plane of motion)", fontsize=9)


def plot(results: dict[str, Trajectory], sc: Scenario, out: Path) -> list[Path]:
    """Write path.png, joint_speeds.png, sigma_min.png and comparison.png to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panel = _PathPanel(results, sc)
    figures = {
        "path.png": (_path_figure(plt, panel), 110),
        "joint_speeds.png": (_speeds_figure(plt, results, sc), 110),
        "sigma_min.png": (_sigma_figure(plt, results, sc), 110),
        "comparison.png": (_summary_figure(plt, panel, results, sc), 90),
    }
    files = []
    for name, (fig, dpi) in figures.items():
        fig.tight_layout()
        files.append(out / name)
        fig.savefig(files[-1], dpi=dpi)
        plt.close(fig)
    return files


def _path_figure(plt, panel: _PathPanel):
    fig, ax = plt.subplots(figsize=(6, 5))
    panel.draw(ax)
    return fig


def coinciding(results: dict[str, Trajectory], atol: float = 1e-8) -> dict[str, str]:
    """Controllers whose commands equal an earlier one's on every tick (within ``atol``
    rad/s): ``{later: earlier}`` (e.g. ``{"qp": "dls-clip"}`` while no limit binds)."""
    same: dict[str, str] = {}
    names = list(results)
    for i, name in enumerate(names):
        for earlier in names[:i]:
            a, b = results[name].qdot, results[earlier].qdot
            if earlier not in same and a.shape == b.shape and np.allclose(a, b, atol=atol):
                same[name] = earlier
                break
    return same


def reversals_at_limit(qdot: np.ndarray, limits: np.ndarray, rtol: float = 1e-6) -> int:
    """Ticks on which some joint jumps from one speed limit to the opposite one
    (bang-bang chatter: ``qdot_i`` goes from +limit_i to −limit_i or back)."""
    at = np.abs(qdot) >= (1 - rtol) * limits
    flips = (np.sign(qdot[1:]) != np.sign(qdot[:-1])) & at[1:] & at[:-1]
    return int(flips.any(axis=1).sum())


def _label(name: str, same: dict[str, str]) -> str:
    return f"{name} (= {same[name]})" if name in same else name


def _speeds_figure(plt, results: dict[str, Trajectory], sc: Scenario):
    """Signed qdot_i(t) per controller, one row each, with every joint's ±limit: the
    bang-bang chatter between +limit and −limit shows (|qdot| would hide it)."""
    same = coinciding(results)
    fig, axes = plt.subplots(
        len(results), 1, figsize=(7, 1.7 * len(results) + 0.6), sharex=True, squeeze=False
    )
    for ax, (name, tr) in zip(axes[:, 0], results.items()):
        for i in range(tr.qdot.shape[1]):
            ax.plot(tr.t, tr.qdot[:, i], lw=0.8, label=f"joint {i + 1}")
        for k, v in enumerate(np.unique(sc.speed_limits)):
            label = "±limit" if k == 0 else None
            ax.axhline(v, color="k", ls="--", lw=0.7, label=label)
            ax.axhline(-v, color="k", ls="--", lw=0.7)
        flips = reversals_at_limit(tr.qdot, sc.speed_limits)
        note = f", {flips} ticks reversing at the limit" if flips else ""
        ax.set_title(_label(name, same) + note, fontsize=8, loc="left")
        ax.set_ylabel("qdot [rad/s]", fontsize=7)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=6, ncol=4, loc="upper right")
    axes[-1, 0].set_xlabel("t [s]")
    return fig


def _draw_sigma(ax, results: dict[str, Trajectory], sc: Scenario) -> None:
    """σ_min(J_p)(t) per controller on a log axis (no floor: a zero σ_min is not
    drawn), with λ as a labelled line."""
    same = coinciding(results)
    for name, tr in results.items():
        ls = "--" if name in same else "-"
        ax.semilogy(tr.t, tr.sigma_min, color=COLORS[name], ls=ls, lw=1.0, label=_label(name, same))
    ax.axhline(sc.damping, color="k", ls=":", lw=0.8)
    ax.annotate(
        f"λ = {sc.damping:g}",
        (ax.get_xlim()[1], sc.damping),
        xytext=(-4, 3),
        textcoords="offset points",
        ha="right",
        fontsize=7,
    )
    ax.set_xlabel("t [s]")
    ax.set_ylabel("σ_min(J_p) [m/rad]")
    ax.grid(alpha=0.3)


def _sigma_figure(plt, results: dict[str, Trajectory], sc: Scenario):
    """σ_min(J_p)(t) per controller (log scale), with λ."""
    fig, ax = plt.subplots(figsize=(6, 3.2))
    _draw_sigma(ax, results, sc)
    ax.legend(fontsize=7)
    return fig


def _summary_figure(plt, panel: _PathPanel, results: dict[str, Trajectory], sc: Scenario):
    """The README figure: path, the fastest joint's speed relative to its limit (signed,
    so the chatter shows), σ_min side by side."""
    same = coinciding(results)
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6))
    panel.draw(axes[0])
    for name, tr in results.items():
        ratio = tr.qdot / sc.speed_limits  # each joint against its own limit
        worst = int(np.argmax(np.abs(ratio).max(axis=0)))
        ls = "--" if name in same else "-"
        label = f"{_label(name, same)}: joint {worst + 1}"
        axes[1].plot(tr.t, ratio[:, worst], color=COLORS[name], ls=ls, lw=0.9, label=label)
    for v in (1.0, -1.0):
        axes[1].axhline(v, color="k", ls="--", lw=0.8)
    axes[1].set_xlabel("t [s]")
    axes[1].set_ylabel("qdot_i / limit_i (fastest joint)")
    axes[1].set_title("joint speed against its limit (±1)", fontsize=9)
    axes[1].legend(fontsize=6)
    axes[1].grid(alpha=0.3)
    _draw_sigma(axes[2], results, sc)
    axes[2].set_title("distance to the singularity", fontsize=9)
    return fig
