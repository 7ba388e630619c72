"""The one exception hierarchy of qpik: every public error derives from QpikError."""

from __future__ import annotations

from collections.abc import Iterable


class QpikError(Exception):
    """Root of every error qpik raises on purpose."""


class InvalidValueError(QpikError, ValueError):
    """A number or array is NaN/inf, has the wrong shape, or is out of its range."""


class UnknownNameError(QpikError, KeyError):
    """A name (scene, frame, joint, backend, keyframe, ...) does not exist.

    The message lists the valid choices.
    """

    def __init__(self, kind: str, name: object, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = sorted(str(v) for v in valid)
        super().__init__(f"unknown {kind} {name!r}; valid choices: {self.valid}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class UnknownSceneError(UnknownNameError):
    """No scene of that name ships with qpik."""


class InvalidFrameError(UnknownNameError):
    """No body/site/geom of that name in the model."""


class InvalidJointError(UnknownNameError):
    """No joint of that name in the model."""


class UnknownBackendError(UnknownNameError):
    """No backend of that name, or it is not installed."""


class ConfigError(QpikError, ValueError):
    """A controller description (TOML file or mapping) is malformed."""


class SolverError(QpikError, RuntimeError):
    """The backend failed to produce a finite solution and no fallback was set.

    Attributes:
        status: What happened, as it would have appeared in ``Solution.status``.
        problem: The problem that failed (``qpik.Problem``), for inspection.
    """

    def __init__(self, message: str, status: str = "failed", problem: object = None):
        super().__init__(message)
        self.status = status
        self.problem = problem


class SimulationError(QpikError, RuntimeError):
    """The physics simulation diverged or MuJoCo reset its state (a bad position,
    velocity or acceleration), so the measured state is no longer the arm's.

    Attributes:
        time: Simulation time (s) at the start of the control period it happened in.
    """

    def __init__(self, message: str, time: float):
        super().__init__(message)
        self.time = time


class TargetNotSetError(QpikError, RuntimeError):
    """A task was solved before its target was set."""
