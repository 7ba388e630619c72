"""Controllers described in TOML or a mapping, built with one call.

Minimal file (every key shown is optional except ``scene`` and ``tasks``)::

    scene = "ur5e"            # a name of qpik.scenes.names()
    backend = "daqp"          # a name of qpik.backends.available()
    damping = 0.01            # λ, or a table: {type = "manipulability", lambda_max, w0}
                              #               or {type = "sigma", lambda_max, epsilon}
    limit_mode = "qp"         # "qp" | "clip" | "scale"
    dt = 0.002                # s
    start = "home"            # keyframe of the initial configuration
    fallback = "clip"         # omit to raise on a backend failure

    [backend_settings]        # passed to the backend, e.g. eps_abs = 1e-7 for osqp

    [[tasks]]
    type = "FrameTask"        # FrameTask | PostureTask | DampingTask
    name = "tool"             # optional: controller.tasks["tool"]
    frame_name = "attachment_site"
    frame_type = "site"
    position_cost = 1.0
    orientation_cost = 1.0
    gain = 1.0

    [[limits]]                # omitted: ConfigurationLimit + VelocityLimit (scene's)
    type = "VelocityLimit"    # limits = 2.0 | [..] | {joint = value}; omitted: scene's
    [[limits]]
    type = "ConfigurationLimit"   # gain, margin
    [[limits]]
    type = "AccelerationLimit"    # limits (rad/s²)

Unknown keys and wrong types raise :class:`~qpik.ConfigError` naming the key. A
FrameTask starts with its target at the frame's current pose and a PostureTask at the
start configuration (``target = "home"`` or a list of ``nq`` numbers picks another).
"""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from . import scenes
from .configuration import Configuration
from .controller import Controller
from .damping import ConstantDamping, ManipulabilityDamping, SingularValueDamping
from .exceptions import ConfigError, QpikError
from .limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
from .solver import Solver
from .tasks import DampingTask, FrameTask, PostureTask

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

_NUM = (int, float)
_VEC = (int, float, list)
_TOP = {
    "scene": (str,),
    "backend": (str,),
    "damping": (int, float, dict),
    "limit_mode": (str,),
    "dt": _NUM,
    "start": (str,),
    "fallback": (str,),
    "always_qp": (bool,),
    "backend_settings": (dict,),
    "tasks": (list,),
    "limits": (list,),
}
_TASKS = {
    "FrameTask": {
        "frame_name": (str,),
        "frame_type": (str,),
        "position_cost": _VEC,
        "orientation_cost": _VEC,
        "gain": _NUM,
    },
    "PostureTask": {"cost": _VEC, "gain": _NUM, "target": (str, list)},
    "DampingTask": {"cost": _VEC},
}
_LIMITS = {
    "VelocityLimit": {"limits": (int, float, list, dict)},
    "ConfigurationLimit": {"gain": _NUM, "margin": _NUM},
    "AccelerationLimit": {"limits": (int, float, list, dict)},
}
_DAMPING = {
    "constant": {"lambda": _NUM},
    "manipulability": {"lambda_max": _NUM, "w0": _NUM},
    "sigma": {"lambda_max": _NUM, "epsilon": _NUM},
}
_REQUIRED = {"FrameTask": ("frame_name",), "PostureTask": ("cost",), "DampingTask": ("cost",)}


def _check(where: str, table: Mapping[str, Any], schema: Mapping[str, tuple]) -> None:
    for key, value in table.items():
        if key not in schema:
            raise ConfigError(f"unknown key {where}{key!r}; valid keys: {sorted(schema)}")
        types = schema[key]
        if isinstance(value, bool) and bool not in types:
            raise ConfigError(f"key {where}{key!r} must be {_names(types)}, got {value!r}")
        if not isinstance(value, types):
            raise ConfigError(f"key {where}{key!r} must be {_names(types)}, got {value!r}")


def _names(types: tuple) -> str:
    words = {
        int: "a number",
        float: "a number",
        str: "a string",
        list: "a list",
        dict: "a table",
        bool: "true/false",
    }
    return " or ".join(dict.fromkeys(words[t] for t in types))


def _read(config: str | Path | Mapping[str, Any]) -> dict[str, Any]:
    if isinstance(config, Mapping):
        return dict(config)
    path = Path(config)
    try:
        with path.open("rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def _damping(value: Any) -> Any:
    if not isinstance(value, dict):
        return ConstantDamping(value)
    kind = value.get("type")
    if kind not in _DAMPING:
        raise ConfigError(f"key 'damping.type' must be one of {sorted(_DAMPING)}, got {kind!r}")
    params = {k: v for k, v in value.items() if k != "type"}
    _check("damping.", params, _DAMPING[kind])
    if kind == "constant":
        return ConstantDamping(params.get("lambda", 0.0))
    if kind == "manipulability":
        return ManipulabilityDamping(params["lambda_max"], params["w0"])
    return SingularValueDamping(params["lambda_max"], params["epsilon"])


def _item(kind_table: Mapping[str, dict], where: str, item: Any) -> tuple[str, dict]:
    if not isinstance(item, dict):
        raise ConfigError(f"{where} must be a table, got {item!r}")
    kind = item.get("type")
    if kind not in kind_table:
        raise ConfigError(f"key {where}.type must be one of {sorted(kind_table)}, got {kind!r}")
    params = {k: v for k, v in item.items() if k not in ("type", "name")}
    if "name" in item and not isinstance(item["name"], str):
        raise ConfigError(f"key {where}.name must be a string, got {item['name']!r}")
    _check(f"{where}.", params, kind_table[kind])
    for key in _REQUIRED.get(kind, ()):
        if key not in params:
            raise ConfigError(f"{where} ({kind}) needs key {key!r}")
    return kind, params


def load_controller(
    config: str | Path | Mapping[str, Any], model: mujoco.MjModel | None = None
) -> Controller:
    """Build model, configuration, tasks, limits and solver from a TOML file or mapping.

    Args:
        config: Path of a TOML file, or the same content as a mapping.
        model: Use this model instead of loading ``scene``.

    Raises:
        ConfigError: unknown key, wrong type, or a value rejected by a constructor
            (the message names the key and keeps the original reason).
    """
    cfg = _read(config)
    _check("", cfg, _TOP)
    if "scene" not in cfg and model is None:
        raise ConfigError(f"key 'scene' is required (one of {scenes.names()})")
    if "tasks" not in cfg:
        raise ConfigError("key 'tasks' is required (a list of [[tasks]] tables)")
    where = "scene"
    try:
        if model is None:
            model = scenes.load(cfg["scene"])
        where = "start"
        configuration = Configuration(model)
        if "start" in cfg or model.nkey:
            configuration.update_from_keyframe(cfg.get("start", "home"))
        tasks, named = [], {}
        for i, item in enumerate(cfg["tasks"]):
            where = f"tasks[{i}]"
            kind, params = _item(_TASKS, where, item)
            if kind == "FrameTask":
                task = FrameTask(model=model, **params)
                task.set_target_from_configuration(configuration)
            elif kind == "PostureTask":
                target = params.pop("target", None)
                task = PostureTask(model, **params)
                if isinstance(target, str):
                    kid = model.key(target).id if target in _keys(model) else None
                    if kid is None:
                        raise ConfigError(
                            f"{where}.target: unknown keyframe {target!r}; valid: {_keys(model)}"
                        )
                    task.set_target(model.key_qpos[kid])
                elif target is not None:
                    task.set_target(np.asarray(target, dtype=float))
                else:
                    task.set_target_from_configuration(configuration)
            else:
                task = DampingTask(model, **params)
            tasks.append(task)
            named[item.get("name", f"{kind}{i}")] = task
        limits = []
        if "limits" in cfg:
            for i, item in enumerate(cfg["limits"]):
                where = f"limits[{i}]"
                kind, params = _item(_LIMITS, where, item)
                if kind == "AccelerationLimit" and "limits" not in params:
                    raise ConfigError(f"{where} (AccelerationLimit) needs key 'limits'")
                limits.append(
                    {
                        "VelocityLimit": VelocityLimit,
                        "ConfigurationLimit": ConfigurationLimit,
                        "AccelerationLimit": AccelerationLimit,
                    }[kind](model, **params)
                )
        else:
            limits = [ConfigurationLimit(model), VelocityLimit(model)]
        where = "damping"
        damping = _damping(cfg.get("damping", 0.0))
        where = "backend"
        solver = Solver(
            tasks,
            limits,
            damping=damping,
            backend=cfg.get("backend", "daqp"),
            limit_mode=cfg.get("limit_mode", "qp"),
            backend_settings=cfg.get("backend_settings"),
            fallback=cfg.get("fallback"),
            always_qp=cfg.get("always_qp", False),
            model=model,
        )
        dt = float(cfg.get("dt", 0.002))
        if not np.isfinite(dt) or dt <= 0:
            raise ConfigError(f"key 'dt' must be > 0 s, got {cfg['dt']!r}")
    except ConfigError:
        raise
    except QpikError as exc:
        raise ConfigError(f"{where}: {exc}") from exc
    except TypeError as exc:  # a backend setting the solver does not know, say
        raise ConfigError(f"{where}: {exc}") from exc
    return Controller(solver, configuration, dt, tasks=named)


def _keys(model: mujoco.MjModel) -> list[str]:
    return [model.key(i).name for i in range(model.nkey)]


def load_solver(config: str | Path | Mapping[str, Any], model: mujoco.MjModel | None = None):
    """Only the :class:`~qpik.Solver` of :func:`load_controller` (same arguments)."""
    return load_controller(config, model=model).solver
