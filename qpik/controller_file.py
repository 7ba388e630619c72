"""Controllers described in TOML or a mapping, built with one call.

A file, every key shown (all optional except ``scene`` and ``tasks``)::

    scene = "ur5e"            # a name of qpik.scenes.names(), or an MJCF file "arm.xml"
                              # (relative to this file's folder; for a mapping, to cwd)
    backend = "daqp"          # a name of qpik.backends.available(); default "daqp"
    damping = 0.01            # λ (task units per rad/s); default qpik.solver.DEFAULT_DAMPING
    limit_mode = "qp"         # "qp" | "clip" | "scale"; default "qp"
    dt = 0.002                # control period (s); default 0.002
    start = "home"            # keyframe of the initial configuration; default "home"
                              # if the model has it, else the model's qpos0
    fallback = "clip"         # omit to raise qpik.SolverError on a backend failure
    always_qp = false         # "qp" mode: call the backend even when not needed
    singular_tasks = ["tool"] # task names adaptive damping and diagnostics read;
                              # default: the frame tasks

    [damping]                 # instead of a number, one of:
    type = "manipulability"   # lambda_max (required), w0 (required)
    # type = "sigma"          # lambda_max (required), epsilon (required)
    # type = "constant"       # lambda (required)

    [backend_settings]        # the backend's own settings, checked when loading
    eps_abs = 1e-7            # e.g. for osqp; a wrong name lists the valid ones

    [[tasks]]                 # one table per task, in order
    type = "FrameTask"        # FrameTask | PostureTask | DampingTask
    name = "tool"             # controller.tasks["tool"]; default "<type><index>",
                              # e.g. "FrameTask0"; names must be unique
    frame_name = "attachment_site"  # required
    frame_type = "site"       # "site" | "body" | "geom"
    position_cost = 1.0       # 1/m, a number or 3 numbers
    orientation_cost = 1.0    # 1/rad, a number or 3 numbers (0: position only)
    gain = 1.0                # 1/s
    [[tasks]]
    type = "PostureTask"
    cost = 0.01               # required; a number or nv numbers
    gain = 1.0                # 1/s
    target = "home"           # a keyframe or nq numbers; default: the start
    [[tasks]]
    type = "DampingTask"
    cost = 0.001              # required; a number or nv numbers

    [[limits]]                # omitted: ConfigurationLimit + VelocityLimit (scene's)
    type = "VelocityLimit"    # limits = 2.0 | [nv numbers] | {joint = value} (rad/s);
                              # omitted: the model's custom numeric "velocity_limits"
    [[limits]]
    type = "ConfigurationLimit"   # gain, margin
    [[limits]]
    type = "AccelerationLimit"    # limits (rad/s², required)

Every mistake raises :class:`~qpik.ConfigError` whose message starts with the key
where it is (``scene``, ``tasks[1].name``, ``damping.w0``, ``limits``,
``backend_settings``, ...) and keeps the original reason (valid choices included).
Nothing is built before the whole description has been read. A FrameTask starts with
its target at the frame's current pose and a PostureTask at the start configuration.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from . import backends, scenes
from .configuration import Configuration
from .controller import Controller
from .damping import ConstantDamping, ManipulabilityDamping, SingularValueDamping
from .exceptions import ConfigError, InvalidFrameError, QpikError
from .limits import AccelerationLimit, ConfigurationLimit, VelocityLimit
from .solver import FALLBACKS, LIMIT_MODES, Solver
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
    "singular_tasks": (list,),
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
_LIMIT_TYPES = {
    "VelocityLimit": VelocityLimit,
    "ConfigurationLimit": ConfigurationLimit,
    "AccelerationLimit": AccelerationLimit,
}
_DAMPING = {
    "constant": {"lambda": _NUM},
    "manipulability": {"lambda_max": _NUM, "w0": _NUM},
    "sigma": {"lambda_max": _NUM, "epsilon": _NUM},
}
# Every key of every damping table is required: a schedule has no sensible default.
_REQUIRED = {
    "FrameTask": ("frame_name",),
    "PostureTask": ("cost",),
    "DampingTask": ("cost",),
    "AccelerationLimit": ("limits",),
    **{kind: tuple(schema) for kind, schema in _DAMPING.items()},
}


def _check(where: str, table: Mapping[str, Any], schema: Mapping[str, tuple]) -> None:
    """Raise unless every key of ``table`` is in ``schema`` with a value of its types."""
    for key, value in table.items():
        if key not in schema:
            raise ConfigError(f"unknown key '{where}{key}'; valid keys: {sorted(schema)}")
        types = schema[key]
        if (isinstance(value, bool) and bool not in types) or not isinstance(value, types):
            raise ConfigError(f"key '{where}{key}' must be {_names(types)}, got {value!r}")


def _require(where: str, kind: str, table: Mapping[str, Any]) -> None:
    """Raise naming the first required key of ``kind`` missing from ``table``."""
    for key in _REQUIRED.get(kind, ()):
        if key not in table:
            raise ConfigError(f"key '{where}{key}' is required for {kind!r}")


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


def _read(config: str | os.PathLike | Mapping[str, Any]) -> tuple[dict[str, Any], Path]:
    """The description and the folder relative paths in it start from."""
    if isinstance(config, Mapping):
        return dict(config), Path.cwd()
    path = Path(config)
    try:
        with path.open("rb") as f:
            return tomllib.load(f), path.resolve().parent
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None


def _scene(value: str, base: Path) -> mujoco.MjModel:
    """A scene by name, or an MJCF file (a path ending in ``.xml``, relative to ``base``)."""
    if value in scenes.names():
        return scenes.load(value)
    path = Path(value).expanduser()
    path = path if path.is_absolute() else base / path
    if path.suffix.lower() != ".xml":
        raise ConfigError(
            f"key 'scene': {value!r} is neither a scene name (one of {scenes.names()}) "
            "nor a path to an MJCF .xml file"
        )
    if not path.is_file():
        raise ConfigError(
            f"key 'scene': MJCF file not found: {path} (relative paths start at "
            f"{base}); or use a scene name, one of {scenes.names()}"
        )
    try:
        return mujoco.MjModel.from_xml_path(str(path))
    except ValueError as exc:  # MuJoCo's parser and compiler errors
        raise ConfigError(f"key 'scene': MuJoCo cannot load {path}: {exc}") from None


def _damping(value: Any) -> Any:
    """A schedule from a number or a ``[damping]`` table (checked: the keys)."""
    if not isinstance(value, dict):
        return ConstantDamping(value)
    kind = value.get("type")
    if kind not in _DAMPING:
        raise ConfigError(f"key 'damping.type' must be one of {sorted(_DAMPING)}, got {kind!r}")
    params = {k: v for k, v in value.items() if k != "type"}
    _check("damping.", params, _DAMPING[kind])
    _require("damping.", kind, params)
    if kind == "constant":
        return ConstantDamping(params["lambda"])
    if kind == "manipulability":
        return ManipulabilityDamping(params["lambda_max"], params["w0"])
    return SingularValueDamping(params["lambda_max"], params["epsilon"])


def _item(
    kind_table: Mapping[str, dict], where: str, item: Any, named: bool = False
) -> tuple[str, dict]:
    """Type and parameters of one ``[[tasks]]`` / ``[[limits]]`` table, keys checked
    (``named``: it may have a ``name``)."""
    if not isinstance(item, dict):
        raise ConfigError(f"{where} must be a table, got {item!r}")
    kind = item.get("type")
    if kind not in kind_table:
        raise ConfigError(f"key '{where}.type' must be one of {sorted(kind_table)}, got {kind!r}")
    params = {k: v for k, v in item.items() if k != "type"}
    _check(f"{where}.", params, {**kind_table[kind], "name": (str,)} if named else kind_table[kind])
    _require(f"{where}.", kind, params)
    return kind, params


def _task_names(items: list) -> list[str]:
    """Each task's name (its own, or ``"<type><index>"``); raises on a repeated one."""
    names: list[str] = []
    for i, item in enumerate(items):
        name = item.get("name", f"{item['type']}{i}")
        if not name:
            raise ConfigError(f"key 'tasks[{i}].name' must not be empty")
        if name in names:
            j = names.index(name)
            theirs = "the name" if "name" in items[j] else "the default name"
            mine = f"tasks[{i}].name" if "name" in item else f"tasks[{i}] (default name)"
            raise ConfigError(
                f"key '{mine}': {name!r} is already {theirs} of tasks[{j}]; task names "
                "must be unique"
            )
        names.append(name)
    return names


def load_controller(
    config: str | os.PathLike | Mapping[str, Any], model: mujoco.MjModel | None = None
) -> Controller:
    """Build model, configuration, tasks, limits and solver from a TOML file or mapping.

    Args:
        config: Path of a TOML file, or the same content as a mapping (the format is in
            this module's docstring).
        model: Use this model instead of loading ``scene``.

    Returns:
        A :class:`~qpik.Controller`; ``controller.tasks`` holds the tasks by name.

    Raises:
        ConfigError: unknown key, wrong type, missing required key, or a value rejected
            by a constructor; the message starts with the key and keeps the reason.
    """
    cfg, base = _read(config)
    # Keys first, all of them: nothing is built from a description with a typo.
    _check("", cfg, _TOP)
    if "scene" not in cfg and model is None:
        raise ConfigError(
            f"key 'scene' is required (one of {scenes.names()}, or an MJCF .xml path)"
        )
    if "tasks" not in cfg:
        raise ConfigError("key 'tasks' is required (a list of [[tasks]] tables)")
    items = [_item(_TASKS, f"tasks[{i}]", it, named=True) for i, it in enumerate(cfg["tasks"])]
    names = _task_names(cfg["tasks"])
    limit_items = [_item(_LIMITS, f"limits[{i}]", it) for i, it in enumerate(cfg.get("limits", []))]
    if cfg.get("limit_mode", "qp") not in LIMIT_MODES:
        raise ConfigError(
            f"key 'limit_mode' must be one of {list(LIMIT_MODES)}, got {cfg['limit_mode']!r}"
        )
    if cfg.get("fallback") not in FALLBACKS:
        valid = [f for f in FALLBACKS if f is not None]
        raise ConfigError(
            f"key 'fallback' must be one of {valid} (or omitted), got {cfg['fallback']!r}"
        )
    backend = cfg.get("backend", "daqp")
    if backend not in backends.available():
        raise ConfigError(
            f"key 'backend': unknown backend {backend!r}; valid choices: {backends.available()}"
        )
    dt = float(cfg.get("dt", 0.002))
    if not np.isfinite(dt) or dt <= 0:
        raise ConfigError(f"key 'dt' must be finite and > 0 s, got {cfg['dt']!r}")
    for i, name in enumerate(cfg.get("singular_tasks", [])):
        if name not in names:
            raise ConfigError(
                f"key 'singular_tasks[{i}]': unknown task {name!r}; valid choices: {names}"
            )

    where = "scene"
    try:
        if model is None:
            model = _scene(cfg["scene"], base)
        where = "start"
        configuration = Configuration(model)
        if "start" in cfg or "home" in _keys(model):
            configuration.update_from_keyframe(cfg.get("start", "home"))
        tasks = []
        for i, ((kind, params), name) in enumerate(zip(items, names)):
            where = f"tasks[{i}]"
            tasks.append(_task(kind, params, name, model, configuration, where))
        limits = []
        for i, (kind, params) in enumerate(limit_items):
            where = f"limits[{i}]"
            limits.append(_LIMIT_TYPES[kind](model, **params))
        if "limits" not in cfg:
            where = "limits"
            limits = _default_limits(model)
        where = "damping"
        solver_options: dict[str, Any] = {}
        if "damping" in cfg:  # else the Solver's default λ (see DEFAULT_DAMPING)
            solver_options["damping"] = _damping(cfg["damping"])
        if "singular_tasks" in cfg:
            solver_options["singular_tasks"] = [
                tasks[names.index(n)] for n in cfg["singular_tasks"]
            ]
        where = "backend_settings"
        settings = dict(cfg.get("backend_settings", {}))
        backends.make(backend, **settings)  # the backend checks names and values
        where = "backend"
        solver = Solver(
            tasks,
            limits,
            backend=backend,
            limit_mode=cfg.get("limit_mode", "qp"),
            backend_settings=settings,
            fallback=cfg.get("fallback"),
            always_qp=cfg.get("always_qp", False),
            model=model,
            **solver_options,
        )
    except ConfigError:
        raise
    except (QpikError, TypeError) as exc:  # TypeError: a value a constructor refused
        raise ConfigError(f"{where}: {exc}") from exc
    return Controller(solver, configuration, dt, tasks=dict(zip(names, tasks)))


def _task(
    kind: str,
    params: dict[str, Any],
    name: str,
    model: mujoco.MjModel,
    configuration: Configuration,
    where: str,
) -> FrameTask | PostureTask | DampingTask:
    """One task, its target at the start configuration unless the table gives one."""
    params = {k: v for k, v in params.items() if k != "name"}
    if kind == "FrameTask":
        try:
            task = FrameTask(model=model, name=name, **params)
        except InvalidFrameError as exc:
            raise ConfigError(f"{where}.frame_name: {exc}") from exc
        task.set_target_from_configuration(configuration)
        return task
    if kind == "DampingTask":
        return DampingTask(model, name=name, **params)
    target = params.pop("target", None)
    task = PostureTask(model, name=name, **params)
    if isinstance(target, str):
        if target not in _keys(model):
            raise ConfigError(
                f"{where}.target: unknown keyframe {target!r}; valid choices: {_keys(model)}"
            )
        task.set_target(model.key_qpos[model.key(target).id])
    elif target is not None:
        try:
            task.set_target(np.asarray(target, dtype=float))
        except (QpikError, ValueError) as exc:
            raise ConfigError(f"{where}.target: {exc}") from exc
    else:
        task.set_target_from_configuration(configuration)
    return task


def _default_limits(model: mujoco.MjModel) -> list:
    """``[[limits]]`` omitted: the joint ranges and the model's speed limits."""
    try:
        velocity = VelocityLimit(model)
    except QpikError as exc:
        raise ConfigError(
            "limits: omitted, so the defaults ConfigurationLimit + VelocityLimit (the "
            f"model's speed limits) apply, and {exc}. Give the limits, e.g. [[limits]] "
            'type = "VelocityLimit" with limits = 3.14 (rad/s), and [[limits]] type = '
            '"ConfigurationLimit"'
        ) from exc
    return [ConfigurationLimit(model), velocity]


def _keys(model: mujoco.MjModel) -> list[str]:
    return [model.key(i).name for i in range(model.nkey)]


def load_solver(
    config: str | os.PathLike | Mapping[str, Any], model: mujoco.MjModel | None = None
) -> Solver:
    """Only the :class:`~qpik.Solver` of :func:`load_controller` (same arguments)."""
    return load_controller(config, model=model).solver
