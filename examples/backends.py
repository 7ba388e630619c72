"""One controller from a TOML file, run through every installed QP backend: time per
tick and how far each trajectory lies from daqp's, in one table.

The Panda's tool follows a circle with a 3 cm teleop-style jump every 0.5 s; after each
jump the acceleration limit binds and the QP makes the command (a fifth of the ticks;
on the others the closed form is inside the limits). Writes
backends.txt (the table) and backends.png (median time per tick) to --out.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import qpik

try:
    import tomllib
except ImportError:  # Python 3.10: the same parser, a qpik dependency there
    import tomli as tomllib

HERE = Path(__file__).parent


def run(config: dict, backend: str, ticks: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """q per tick (rad), time per tick (µs), whether the QP backend made the command."""
    ctrl = qpik.load_controller({**config, "backend": backend})
    tool = ctrl.tasks["tool"]
    T0 = tool.target.as_matrix()
    qs, times, by_backend = [], [], []
    for k in range(ticks):
        t = ctrl.time
        T = T0.copy()  # circle r = 0.1 m at 1 rad/s, plus 3 cm more every 0.5 s
        T[:3, 3] += 0.1 * np.array([0, np.sin(t), np.cos(t) - 1]) + [0.03 * (k // 250), 0, 0]
        tool.set_target(T, velocity=[0, 0.1 * np.cos(t), -0.1 * np.sin(t), 0, 0, 0])
        start = time.perf_counter()
        sol = ctrl.step()  # solve + integrate
        times.append(1e6 * (time.perf_counter() - start))
        by_backend.append(sol.backend != "closed_form")
        qs.append(ctrl.configuration.q)
    return np.array(qs), np.array(times), np.array(by_backend)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("config", nargs="?", default=HERE / "configs" / "panda_backends.toml")
    parser.add_argument("--quick", action="store_true", help="600 ticks instead of 2000")
    parser.add_argument("--out", type=Path, default=Path("out/backends"), help="folder")
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    config = tomllib.loads(Path(args.config).read_text())
    names = [n for n in qpik.backends.available() if n != "closed_form"]
    ticks = 600 if args.quick else 2000

    reference, _, _ = run(config, "daqp", ticks)
    lines = [f"{Path(args.config).name}, {ticks} ticks of {config['dt'] * 1e3:g} ms",
             f"{'backend':<20}{'all ticks µs med/p95':>21}{'QP ticks µs med/p95':>21}{'QP %':>6}"
             f"{'max |q − q_daqp| rad':>22}"]  # fmt: skip
    medians = {}
    for name in names:
        q, us, qp = run(config, name, ticks)
        medians[name] = float(np.median(us[qp]))
        gap = float(np.abs(q - reference).max())
        lines.append(f"{name:<20}{np.median(us):>12.1f} /{np.percentile(us, 95):>6.1f}"
                     f"{medians[name]:>13.1f} /{np.percentile(us[qp], 95):>6.1f}"
                     f"{100 * qp.mean():>6.0f}{gap:>22.1e}")  # fmt: skip
    table = "\n".join(lines)
    print(table)
    (args.out / "backends.txt").write_text(table + "\n")

    fig, ax = plt.subplots(figsize=(7, 3.2))
    ax.barh(list(medians), list(medians.values()), color="C0")
    ax.set(
        xlabel="median time of a QP tick [µs] (solve + integrate)",
        title="one controller, every backend",
    )
    ax.invert_yaxis()
    ax.grid(alpha=0.3, axis="x")
    fig.tight_layout()
    fig.savefig(args.out / "backends.png", dpi=80)
    print(f"wrote {args.out / 'backends.txt'}, {args.out / 'backends.png'}")


if __name__ == "__main__":
    main()
