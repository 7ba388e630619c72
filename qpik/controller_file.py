"""Controllers described in TOML or a mapping, built with one call.

A file, every key shown (all optional except ``scene`` and ``tasks``)::

    scene = "ur5e"            # a name of qpik.scenes.names(), or an MJCF file "arm.xml"
                              # (relative to this file's folder; for a mapping, to cwd)
    backend = "daqp"          # a name of qpik.backends.available(); default "daqp"
    damping = 0.01            # λ (task units per rad/s); default qpik.solver.DEFAULT_DAMPING
    limit_mode = "qp"         # "qp" | "clip" | "scale"; default "qp"
    dt = 0.002                # control period (s); default 0.002
    start = "home"            # keyframe of the initial configuration; default: a
                              # shipped scene's home keyframe (qpik.scenes.facts),
                              # else "home" if the model has it, else its qpos0
    fallback = "clip"         # omit to raise qpik.SolverError on a backend failure
    always_qp = false         # "qp" mode: call the backend even when not needed
    curvature = 1.0           # κ of the Solver's curvature term (0: plain DLS)
    singular_tasks = ["tool"] # task names adaptive damping and diagnostics read;
                              # default: the frame tasks
    constraints = ["tool"]    # task names met exactly (Solver(constraints=...))
    primary = ["tool"]        # or: the first priority level (Solver(primary=...))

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
    frame_name = "attachment_site"  # required (a shipped scene's tool frame:
                              # qpik.scenes.facts(scene).tool_frame)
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
    [[limits]]
    type = "CollisionAvoidanceLimit"  # geom_pairs (required): "all" (every pair of
                              # qpik.limits.collision_pairs) or [[["a", "b"], ["floor"]]]
                              # (pairs of geom-name groups); gain, minimum_distance_from_
                              # collisions, collision_detection_distance (m),
                              # bound_relaxation, max_separation_speed (m/s)
    [[limits]]
    type = "FrameVelocityLimit"   # frame_name (required), frame_type, max_linear (m/s),
                              # max_angular (rad/s)

Every mistake raises :class:`~qpik.ConfigError` whose message starts with the key
where it is (``scene``, ``tasks[1].name``, ``tasks[0].frame_type``, ``damping.w0``,
``limits[0].limits``, ``backend_settings``, ...) and keeps the original reason (valid
choices included). Nothing is built before the whole description has been checked
(:mod:`qpik.controller_schema`); then the objects are built in the order of the file.
A FrameTask starts with its target at the frame's current pose and a PostureTask at the
start configuration.
"""

from __future__ import annotations

import contextlib
import os
import sys
from collections.abc import Callable, Iterable, Iterator, Mapping
from pathlib import Path
from typing import Any, cast

import mujoco
import numpy as np

from . import backends, scenes
from .configuration import Configuration
from .controller import Controller
from .controller_schema import Description, Entry, check, key_of
from .damping import (
    ConstantDamping,
    DampingSchedule,
    ManipulabilityDamping,
    SingularValueDamping,
)
from .exceptions import ConfigError, InvalidValueError, QpikError
from .limits import (
    AccelerationLimit,
    CollisionAvoidanceLimit,
    ConfigurationLimit,
    FrameVelocityLimit,
    VelocityLimit,
    collision_pairs,
)
from .solver import Solver
from .tasks import DampingTask, FrameTask, PostureTask

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _collision_limit(model: mujoco.MjModel, geom_pairs: Any, **params: Any) -> Any:
    if geom_pairs == "all":
        geom_pairs = [([a], [b]) for a, b in collision_pairs(model)]
    elif isinstance(geom_pairs, str):
        raise InvalidValueError(
            f'geom_pairs must be "all" or a list of [group_a, group_b], got {geom_pairs!r}'
        )
    return CollisionAvoidanceLimit(model, geom_pairs, **params)


_LIMIT_TYPES: dict[str, Callable[..., Any]] = {
    "VelocityLimit": VelocityLimit,
    "ConfigurationLimit": ConfigurationLimit,
    "AccelerationLimit": AccelerationLimit,
    "CollisionAvoidanceLimit": _collision_limit,
    "FrameVelocityLimit": lambda model, **params: FrameVelocityLimit(model=model, **params),
}
_TASK_TYPES = {"FrameTask": FrameTask, "PostureTask": PostureTask, "DampingTask": DampingTask}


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
    # Every key first: nothing is built from a description with a typo.
    desc = check(cfg, has_model=model is not None)
    if model is None:
        with _blamed("scene"):
            model = _scene(cast(str, desc.scene), base)  # check() required it
    with _blamed("start"):
        configuration = _start(model, desc.start)
    tasks = {t.name: _task(t, model, configuration) for t in desc.tasks}
    limits = _limits(desc.limits, model)
    solver = _solver(desc, tasks, limits, model)
    return Controller(solver, configuration, desc.dt, tasks=tasks)


def load_solver(
    config: str | os.PathLike | Mapping[str, Any], model: mujoco.MjModel | None = None
) -> Solver:
    """Only the :class:`~qpik.Solver` of :func:`load_controller` (same arguments)."""
    return load_controller(config, model=model).solver


@contextlib.contextmanager
def _blamed(where: str, keys: Iterable[str] = ()) -> Iterator[None]:
    """Turn a value a constructor refuses into a ConfigError naming ``where`` — and the
    key of ``keys`` the refusal is about, when its message says (see ``key_of``)."""
    try:
        yield
    except ConfigError:
        raise
    except (QpikError, TypeError) as exc:  # TypeError: a value a constructor refused
        raise ConfigError(f"{key_of(where, exc, keys)}: {exc}") from exc


def _read(config: str | os.PathLike | Mapping[str, Any]) -> tuple[dict[str, Any], Path]:
    """The description and the folder relative paths in it start from."""
    if isinstance(config, Mapping):
        return dict(config), Path.cwd()
    path = Path(config)
    return read_toml(path), path.resolve().parent


def read_toml(path: str | os.PathLike) -> dict[str, Any]:
    """The TOML file at ``path`` as a dict; a file that is missing, unreadable, not
    UTF-8, not TOML or nested beyond what the parser takes is a ConfigError naming it."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"config file not found: {path}") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the file: {exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text (TOML files are): {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{path}: invalid TOML: nested too deeply to read") from None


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


def _start(model: mujoco.MjModel, start: str | None) -> Configuration:
    """The configuration at keyframe ``start``; omitted: the home keyframe, if any."""
    configuration = Configuration(model)
    if start is None:
        try:  # a shipped scene (recognised by its MJCF model name) says which it is
            start = scenes.facts(model).home_keyframe
        except QpikError:
            start = "home"
        if start not in _keys(model):
            return configuration  # the model's qpos0
    configuration.update_from_keyframe(start)
    return configuration


def _task(
    entry: Entry, model: mujoco.MjModel, configuration: Configuration
) -> FrameTask | PostureTask | DampingTask:
    """One task, its target at the start configuration unless the table gives one."""
    params = dict(entry.params)
    target = params.pop("target", None)
    with _blamed(entry.where, params):
        task = _TASK_TYPES[entry.kind](model=model, name=entry.name, **params)
    if isinstance(task, DampingTask):
        return task
    if target is None:
        task.set_target_from_configuration(configuration)
    elif isinstance(target, str):
        if target not in _keys(model):
            raise ConfigError(
                f"{entry.where}.target: unknown keyframe {target!r}; valid choices: {_keys(model)}"
            )
        task.set_target(model.key_qpos[model.key(target).id])
    else:
        try:
            task.set_target(np.asarray(target, dtype=float))
        except (QpikError, ValueError) as exc:  # ValueError: numpy, e.g. a ragged list
            raise ConfigError(f"{entry.where}.target: {exc}") from exc
    return task


def _limits(entries: list[Entry] | None, model: mujoco.MjModel) -> list:
    """The ``[[limits]]`` tables, or the defaults when they are omitted."""
    if entries is None:
        with _blamed("limits"):
            return _default_limits(model)
    limits = []
    for entry in entries:
        with _blamed(entry.where, entry.params):
            limits.append(_LIMIT_TYPES[entry.kind](model, **entry.params))
    return limits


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


def _solver(
    desc: Description, tasks: dict[str, Any], limits: list, model: mujoco.MjModel
) -> Solver:
    """The Solver; the backend's settings checked by the backend itself first."""
    options: dict[str, Any] = {}
    if desc.damping is not None:  # else the Solver's default λ (see DEFAULT_DAMPING)
        options["damping"] = _damping(desc.damping)
    if desc.curvature is not None:  # checked by the Solver (a number >= 0)
        options["curvature"] = desc.curvature
    if desc.singular_tasks is not None:
        options["singular_tasks"] = [tasks[n] for n in desc.singular_tasks]
    held = {*desc.constraints, *desc.primary}
    for key in ("constraints", "primary"):
        if getattr(desc, key):
            options[key] = [tasks[n] for n in getattr(desc, key)]
    with _blamed("backend_settings"):
        backends.make(desc.backend, **desc.backend_settings)  # checks names and values
    with _blamed("backend"):
        return Solver(
            [t for n, t in tasks.items() if n not in held],
            limits,
            backend=desc.backend,
            limit_mode=desc.limit_mode,
            backend_settings=desc.backend_settings,
            fallback=desc.fallback,
            always_qp=desc.always_qp,
            model=model,
            **options,
        )


def _damping(value: float | Entry) -> DampingSchedule:
    """A schedule from a number or the checked ``[damping]`` table."""
    if not isinstance(value, Entry):
        with _blamed("damping"):
            return ConstantDamping(value)
    p = value.params
    with _blamed("damping", p):
        if value.kind == "constant":
            return ConstantDamping(p["lambda"])
        if value.kind == "manipulability":
            return ManipulabilityDamping(p["lambda_max"], p["w0"])
        return SingularValueDamping(p["lambda_max"], p["epsilon"])


def _keys(model: mujoco.MjModel) -> list[str]:
    return [model.key(i).name for i in range(model.nkey)]
