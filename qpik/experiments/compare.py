"""The singularity comparison: pseudoinverse vs DLS vs QP at the workspace edge.

All controllers share one position-only :class:`~qpik.FrameTask` (gain K, 1/s), the
same :class:`~qpik.VelocityLimit` and :class:`~qpik.ConfigurationLimit`; they differ
only in the inverse (λ = 0 or λ > 0, constant or manipulability-triggered) and in how
the limits meet the command (clip, scale, or QP constraints). The loop is kinematic,
``q ← q ⊕ qdot·dt`` (a perfect inner servo).

The default target lies ``margin`` (5 cm) outside the reachable workspace, straight
out from the shoulder through the start position: the support point p* of the
workspace in that direction d is computed (:func:`~qpik.workspace.support_point`) and
the target is p* + margin·d, so its distance to the workspace is exactly ``margin``.
Each controller runs in a :class:`~qpik.Controller` (kinematic plant) with a
:class:`~qpik.Recorder`; the plots are in :mod:`qpik.experiments.plots`.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import cast

import mujoco
import numpy as np

from .. import scenes
from ..configuration import Configuration, frame_id
from ..controller import Controller, Recorder, Tick
from ..damping import DampingSchedule, ManipulabilityDamping
from ..exceptions import InvalidValueError, UnknownNameError
from ..limits import ConfigurationLimit, VelocityLimit
from ..solver import Solver
from ..tasks import FrameTask
from ..terminal import progress_bar
from ..workspace import support_point

CONTROLLERS = ("pinv-clip", "dls-clip", "pinv-scale", "dls-adaptive", "qp")
DESCRIPTIONS = {
    "pinv-clip": "undamped pseudoinverse, per-joint clipping",
    "dls-clip": "DLS (constant λ), per-joint clipping",
    "pinv-scale": "undamped pseudoinverse, one common scale factor",
    "dls-adaptive": "manipulability-triggered DLS, per-joint clipping",
    "qp": "QP with damping λ, limits as constraints",
}


@dataclass
class Scenario:
    """One comparison set-up (SI units: m, rad, s)."""

    scene: str = "ur5e"
    frame: str | None = None  # default: the scene's tool frame (a site)
    start: str | None = None  # default: the scene's home keyframe
    target: np.ndarray | None = None
    margin: float = 0.05
    kp: float = 2.0
    vmax: float | None = None
    damping: float = 0.05
    w0: float | None = None
    dt: float = 0.002
    duration: float = 3.0
    backend: str = "daqp"
    dynamics: bool = False  # through the joint servo in MuJoCo physics (compare_dynamics)
    physics_dt: float = 0.0005

    # Filled by prepare():
    model: mujoco.MjModel = field(init=False, repr=False)
    q_start: np.ndarray = field(init=False, repr=False)
    x_start: np.ndarray = field(init=False, repr=False)
    speed_limits: np.ndarray = field(init=False, repr=False)
    support: np.ndarray | None = field(init=False, default=None)
    direction: np.ndarray | None = field(init=False, default=None)

    def prepare(self) -> Scenario:
        """Load the scene, resolve defaults and the target (idempotent)."""
        if hasattr(self, "model"):
            return self
        facts = scenes.facts(self.scene)
        self.model = scenes.load(self.scene)
        self.frame = self.frame or facts.tool_frame
        self.start = self.start or facts.home_keyframe
        frame_id(self.model, self.frame, "site")
        cfg = Configuration(self.model)
        cfg.update_from_keyframe(self.start)
        self.q_start = cfg.q
        self.x_start = cfg.get_transform_frame_to_world(self.frame, "site").translation()
        if self.vmax is None:
            self.speed_limits = scenes.velocity_limits(self.model)
        else:
            if not np.isfinite(self.vmax) or self.vmax <= 0:
                raise InvalidValueError(f"vmax must be > 0 rad/s, got {self.vmax}")
            self.speed_limits = np.full(self.model.nv, float(self.vmax))
        if self.target is None:
            shoulder = self.shoulder_point(cfg)
            d = self.x_start - shoulder
            _q_star, p_star = support_point(self.model, self.frame, d, self.q_start)
            self.direction = d / np.linalg.norm(d)
            self.support = p_star
            self.target = p_star + self.margin * self.direction
        else:
            t = np.asarray(self.target, dtype=float)
            if t.shape != (3,) or not np.all(np.isfinite(t)):
                raise InvalidValueError(f"target must be 3 finite numbers (m), got {self.target}")
            self.target = t
        if self.w0 is None:
            # Damping switches on in the last part of the approach: below a quarter of
            # the start configuration's manipulability.
            self.w0 = 0.25 * _manipulability(self.model, cfg, self.frame)
        return self

    def shoulder_point(self, cfg: Configuration) -> np.ndarray:
        """World position (m) of the scene's shoulder joint anchor at ``cfg``."""
        jid = self.model.joint(scenes.facts(self.scene).shoulder_joint).id
        return cfg.data.xanchor[jid].copy()


def _manipulability(model: mujoco.MjModel, cfg: Configuration, site: str) -> float:
    jacp = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, cfg.data, jacp, None, model.site(site).id)
    return float(np.prod(np.linalg.svd(jacp, compute_uv=False)))


@dataclass
class Trajectory:
    """Per-tick records of one controller (tick k: state before, command applied)."""

    name: str
    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    x: np.ndarray
    sigma_min: np.ndarray
    manipulability: np.ndarray
    damping: np.ndarray
    at_limit: np.ndarray
    x_final: np.ndarray
    servo: dict[str, float] | None = None  # the servo's figures, with dynamics


def make_solver(name: str, sc: Scenario) -> tuple[Solver, FrameTask]:
    """The solver of controller ``name`` for scenario ``sc`` (prepared)."""
    if name not in CONTROLLERS:
        raise UnknownNameError("controller", name, CONTROLLERS)
    model, frame = sc.model, cast(str, sc.frame)  # sc.frame, sc.w0: set by prepare()
    task = FrameTask(
        frame, "site", position_cost=1.0, orientation_cost=0.0, gain=sc.kp, model=model
    )
    T = np.eye(4)
    T[:3, 3] = sc.target
    task.set_target(T)
    limits = [VelocityLimit(model, sc.speed_limits), ConfigurationLimit(model)]
    kind = {
        "pinv-clip": (0.0, "clip"),
        "dls-clip": (sc.damping, "clip"),
        "pinv-scale": (0.0, "scale"),
        "dls-adaptive": (ManipulabilityDamping(sc.damping, cast(float, sc.w0)), "clip"),
        "qp": (sc.damping, "qp"),
    }[name]
    damping = cast("float | DampingSchedule", kind[0])
    # The textbook's methods exactly: no curvature term (it would damp pinv's chatter).
    solver = Solver(
        [task], limits, damping=damping, limit_mode=kind[1], backend=sc.backend, curvature=0.0
    )
    return solver, task


def run_controller(
    name: str, sc: Scenario, on_tick: Callable[[Tick], object] | None = None
) -> Trajectory:
    """Run controller ``name`` for ``sc.duration`` seconds, kinematically or (with
    ``sc.dynamics``) through the joint servo in physics; ``on_tick`` (e.g. a progress
    bar's step) is called after every tick."""
    sc.prepare()
    solver, _ = make_solver(name, sc)
    plant, log = None, None
    if sc.dynamics:
        from .compare_dynamics import physics_plant

        plant, log = physics_plant(sc.model, sc.physics_dt)
    ctrl = Controller(solver, Configuration(sc.model, sc.q_start), sc.dt, plant=plant)
    sid = sc.model.site(sc.frame).id
    x_start = ctrl.configuration.data.site_xpos[sid].copy()
    recorder = Recorder(_trajectory_fields(sid))
    ctrl.listeners.append(recorder)
    if on_tick is not None:
        ctrl.listeners.append(on_tick)
    ctrl.run(round(sc.duration / sc.dt))
    rec = recorder.arrays()
    # Tick k records the state before its command: x_k is where tick k-1 ended.
    x_after = rec.pop("x_after").reshape(-1, 3)
    x = np.vstack([x_start, x_after[:-1]])
    x_final = x_after[-1] if len(x_after) else x_start
    keep = ("t", "q", "qdot", "sigma_min", "manipulability", "damping", "at_limit")
    servo = None if log is None else log.metrics()
    return Trajectory(name, x=x, x_final=x_final, servo=servo, **{k: rec[k] for k in keep})


def _trajectory_fields(site_id: int) -> dict[str, Callable[[Tick], object]]:
    """The Recorder fields of a comparison run (beyond t, q, qdot, damping)."""
    return {
        "x_after": lambda tick: tick.configuration.data.site_xpos[site_id].copy(),
        "sigma_min": lambda tick: tick.solution.sigma_min,
        "manipulability": lambda tick: tick.solution.manipulability,
        "at_limit": lambda tick: bool(tick.solution.at_velocity_limit.any()),
    }


def run(sc: Scenario, controllers: Sequence[str] = CONTROLLERS) -> dict[str, Trajectory]:
    """Every controller of ``controllers`` on scenario ``sc``."""
    sc.prepare()
    for name in controllers:
        if name not in CONTROLLERS:
            raise UnknownNameError("controller", name, CONTROLLERS)
    bar = progress_bar(len(controllers) * round(sc.duration / sc.dt), "tick", "qpik compare")
    try:
        return {name: run_controller(name, sc, lambda _: bar.update()) for name in controllers}
    finally:
        bar.close()


def line_distance(x: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) of points ``x`` (N×3) from the straight line through a and b."""
    u = (b - a) / np.linalg.norm(b - a)
    r = x - a
    return np.linalg.norm(r - np.outer(r @ u, u), axis=1)


def metrics(tr: Trajectory, sc: Scenario) -> dict[str, float | None]:
    """The numbers of the comparison table (SI units)."""
    sat = tr.at_limit
    path = np.vstack([tr.x, tr.x_final])
    acc = np.abs(np.diff(tr.qdot, axis=0)) / sc.dt if len(tr.qdot) > 1 else np.zeros(1)
    return {
        "saturated_fraction": float(sat.mean()),
        "first_saturation_s": float(tr.t[np.argmax(sat)]) if sat.any() else None,
        "max_line_deviation_m": float(
            line_distance(path, sc.x_start, cast("np.ndarray", sc.target)).max()  # prepared
        ),
        "final_error_m": float(np.linalg.norm(sc.target - tr.x_final)),
        "final_joint_speed_rad_s": float(np.linalg.norm(tr.qdot[-1])),
        "path_length_m": float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()),
        "max_joint_acceleration_rad_s2": float(acc.max()),
        "min_sigma_min": float(np.nanmin(tr.sigma_min)),
        **(tr.servo or {}),
    }


def save(results: dict[str, Trajectory], sc: Scenario, out: Path) -> dict[str, dict]:
    """Write ``<name>.npz`` per controller and ``metrics.json``; return the metrics."""
    out.mkdir(parents=True, exist_ok=True)
    table = {}
    for name, tr in results.items():
        np.savez(
            out / f"{name}.npz",
            t=tr.t,
            q=tr.q,
            qdot=tr.qdot,
            x=tr.x,
            sigma_min=tr.sigma_min,
            manipulability=tr.manipulability,
            damping=tr.damping,
            at_limit=tr.at_limit,
            x_final=tr.x_final,
        )
        table[name] = metrics(tr, sc)
    meta = {
        "scene": sc.scene,
        "frame": sc.frame,
        "start": sc.start,
        "x_start_m": sc.x_start.tolist(),
        "target_m": np.asarray(sc.target).tolist(),
        "support_point_m": None if sc.support is None else sc.support.tolist(),
        "distance_outside_workspace_m": None if sc.support is None else sc.margin,
        "kp_per_s": sc.kp,
        "speed_limits_rad_s": sc.speed_limits.tolist(),
        "damping": sc.damping,
        "w0": sc.w0,
        "dt_s": sc.dt,
        "duration_s": sc.duration,
        "backend": sc.backend,
        "dynamics": sc.dynamics,
        "physics_dt_s": sc.physics_dt if sc.dynamics else None,
    }
    (out / "metrics.json").write_text(
        json.dumps({"scenario": meta, "controllers": table}, indent=2)
    )
    return table


def format_table(table: dict[str, dict]) -> str:
    """The comparison as a fixed-width text table."""
    head = (
        f"{'controller':<13}{'sat.%':>7}{'1st sat s':>10}{'dev. mm':>9}{'err. mm':>9}"
        f"{'|qdot| end':>11}{'path m':>8}{'max acc':>10}"
    )
    lines = [head, "-" * len(head)]
    for name, m in table.items():
        first = "-" if m["first_saturation_s"] is None else f"{m['first_saturation_s']:.3f}"
        lines.append(
            f"{name:<13}{100 * m['saturated_fraction']:>7.1f}{first:>10}"
            f"{1e3 * m['max_line_deviation_m']:>9.2f}{1e3 * m['final_error_m']:>9.2f}"
            f"{m['final_joint_speed_rad_s']:>11.2e}{m['path_length_m']:>8.3f}"
            f"{m['max_joint_acceleration_rad_s2']:>10.1f}"
        )
    return "\n".join(lines)
