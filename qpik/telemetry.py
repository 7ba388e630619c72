"""A run's telemetry: per-tick arrays recorded by a :class:`~qpik.Recorder`, saved to and
loaded from one ``.npz`` file.

Record, save, load::

    from qpik import telemetry
    recorder = qpik.Recorder(telemetry.frame_fields(ctrl.model, tool))
    ctrl.listeners.append(recorder)
    ctrl.run(2000, before_tick=move_target)
    telemetry.save("run.npz", recorder.arrays(), scene="ur5e", dt=ctrl.dt)
    run = telemetry.load("run.npz")
    run.arrays["error"], run.meta["dt"]

The file holds one array per field (first axis: tick) and ``meta`` (a JSON object of
plain numbers and strings); ``numpy.load(path)`` reads it too, without qpik.

Fields of :class:`~qpik.Recorder`: ``t`` (s, start of the tick), ``q`` (rad or m,
before the tick), ``qdot`` (rad/s, the command), ``damping`` (λ), ``status`` (str).
:func:`frame_fields` adds, for one frame task, ``target`` (m), ``position`` (m, the
frame before the tick: both at time t, so the error has no one-tick lag),
``error`` (m), ``orientation_error`` (rad) and ``sigma_min`` (σ_min of the watched
tasks; m/rad for position rows).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple, cast

import mujoco
import numpy as np
from mink.constants import FRAME_TO_POS_ATTR, FRAME_TO_XMAT_ATTR

from .controller import Tick
from .exceptions import InvalidValueError
from .tasks import FrameTask

if TYPE_CHECKING:
    import mink

__all__ = ["Telemetry", "frame_fields", "load", "save"]

_META_KEY = "__meta__"


class Telemetry(NamedTuple):
    """A loaded run: ``arrays`` by field name (first axis: tick) and ``meta``.

    Its repr is a summary: the ticks, each field's shape and dtype, and the metadata
    (the arrays themselves are in ``arrays``)."""

    arrays: dict[str, np.ndarray]
    meta: dict[str, object]

    def __repr__(self) -> str:
        lengths = sorted({len(a) for a in self.arrays.values() if a.ndim})
        ticks = "/".join(str(n) for n in lengths) or "0"
        fields = ", ".join(f"{name} {a.shape} {a.dtype}" for name, a in self.arrays.items())
        meta = repr(self.meta)
        if len(meta) > 200:
            meta = "{" + ", ".join(repr(k) for k in self.meta) + "} (keys)"
        return f"Telemetry({ticks} ticks; arrays: {fields or 'none'}; meta: {meta})"


def frame_fields(model: mujoco.MjModel, task: FrameTask) -> dict[str, Callable[[Tick], object]]:
    """Recorder fields for ``task``'s frame, taken at the start of each tick (its ``q``,
    put through MuJoCo's kinematics on a scratch ``MjData``) against that tick's target."""
    data = mujoco.MjData(model)
    fid = mujoco.mj_name2id(
        model, getattr(mujoco.mjtObj, f"mjOBJ_{task.frame_type.upper()}"), task.frame_name
    )
    pos, mat = FRAME_TO_POS_ATTR[task.frame_type], FRAME_TO_XMAT_ATTR[task.frame_type]
    seen: dict[str, Any] = {"tick": None}

    def frame(tick: Tick) -> tuple[np.ndarray, np.ndarray]:  # (p, R) at the tick's start
        if seen["tick"] is not tick:  # once per tick, whichever field asks first
            data.qpos[:] = tick.q
            mujoco.mj_kinematics(model, data)
            p, R = getattr(data, pos)[fid].copy(), getattr(data, mat)[fid].reshape(3, 3)
            seen.update(tick=tick, p=p, R=R.copy())
        return seen["p"], seen["R"]

    # The tick solved the task, so its target is set (the casts below).
    def orientation_error(tick: Tick) -> float:  # rad, angle of R_targetᵀ R
        R_err = cast("mink.SE3", task.target).rotation().as_matrix().T @ frame(tick)[1]
        return math.acos(max(-1.0, min(1.0, (np.trace(R_err) - 1.0) / 2.0)))

    return {
        "target": lambda tick: cast("mink.SE3", task.target).translation().copy(),
        "position": lambda tick: frame(tick)[0],
        "error": lambda tick: float(
            np.linalg.norm(cast("mink.SE3", task.target).translation() - frame(tick)[0])
        ),
        "orientation_error": orientation_error,
        "sigma_min": lambda tick: tick.solution.sigma_min,
    }


def save(path: str | Path, arrays: Mapping[str, np.ndarray], **meta: object) -> Path:
    """Write ``arrays`` (e.g. ``Recorder.arrays()``) and ``meta`` (numbers, strings,
    lists of them) to ``path`` (``.npz`` appended if missing); the parent folder is made."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_name(path.name + ".npz")
    if _META_KEY in arrays:
        raise InvalidValueError(f"{_META_KEY!r} is reserved for the metadata")
    try:
        meta_text = json.dumps(meta)
    except TypeError as exc:
        raise InvalidValueError(f"meta must be numbers, strings or lists: {exc}") from None
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(  # the casts: mypy would check each name against allow_pickle: bool
        path,
        **cast("dict[str, Any]", {k: np.asarray(v) for k, v in arrays.items()}),
        **cast("dict[str, Any]", {_META_KEY: np.array(meta_text)}),
    )
    return path


def load(path: str | Path) -> Telemetry:
    """Read a file written by :func:`save` (no pickles: plain arrays and JSON)."""
    with np.load(Path(path), allow_pickle=False) as f:
        arrays = {k: f[k] for k in f.files if k != _META_KEY}
        meta = json.loads(str(f[_META_KEY])) if _META_KEY in f.files else {}
    return Telemetry(arrays, meta)
