"""The ten-line API: the UR5e tool to a pose (position and orientation), the error
printed as it converges. Writes minimal.png (error against time) to --out."""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import qpik
from qpik import video

parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("--quick", action="store_true", help="1 s instead of 3 s")
parser.add_argument("--out", type=Path, default=Path("out/minimal"), help="output folder")
parser.add_argument("--viewer", action="store_true", help="watch in MuJoCo's viewer")
args = parser.parse_args()

# --- the ten lines ---------------------------------------------------------------------
model = qpik.scenes.load("ur5e")
cfg = qpik.Configuration.from_keyframe(model, "home")
tool = qpik.FrameTask("attachment_site", position_cost=1.0, orientation_cost=0.5, gain=5.0)
T_world_target = cfg.get_transform_frame_to_world("attachment_site", "site").as_matrix()
T_world_target[:3, 3] += [0.1, -0.2, -0.1]  # m: 0.245 m away, same orientation
tool.set_target(T_world_target)
limits = [qpik.ConfigurationLimit(model), qpik.VelocityLimit(model)]  # ranges, rad/s
solver = qpik.Solver([tool], limits, damping=0.01)  # λ; QP (daqp) only when a limit binds
ctrl = qpik.Controller(solver, cfg, dt=0.002)  # s
# ---------------------------------------------------------------------------------------

view = video.Viewer(model, cfg.data, enabled=args.viewer)
times, errors = [], []
print(f"{'t [s]':>6} {'position error [m]':>19} {'orientation error [rad]':>24}  status")
for k in range(round((1.0 if args.quick else 3.0) / ctrl.dt)):
    error = tool.compute_error(cfg)  # (p_d − p, log(R_d Rᵀ)): m, rad
    times.append(ctrl.time)
    errors.append(np.linalg.norm(error[:3]))
    sol = ctrl.step()  # solve, then integrate q ← q ⊕ qdot·dt
    if k % 250 == 0:
        print(
            f"{times[-1]:6.2f} {errors[-1]:19.2e} {np.linalg.norm(error[3:]):24.2e}  {sol.status}"
        )
    if k % 10 == 0:
        view.sync(T_world_target[:3, 3], pause=10 * ctrl.dt)  # about real time
view.close()

args.out.mkdir(parents=True, exist_ok=True)
fig, ax = plt.subplots(figsize=(5, 3))
ax.semilogy(times, np.array(errors) * 1e3)
ax.set(xlabel="t [s]", ylabel="position error [mm]", title="UR5e tool to a pose, K = 5 /s")
ax.grid(alpha=0.3)
fig.tight_layout()
fig.savefig(args.out / "minimal.png", dpi=80)
print(f"wrote {args.out / 'minimal.png'}")
