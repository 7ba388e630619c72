"""The benches' regression checks: thresholds on a run's figures that ``--check`` (the
correctness checks) and ``--check-speed`` (the speed checks) gate.

A check is a threshold on a figure of the run, printed as ``check <figure> ≤ <bound>:
ok`` or ``: FAILED (<worst value>, <where>)``; every check is printed. A correctness
check (a limit excess, a distance to the reference's answer, a success rate) fails the
run under ``--check``; a speed check (a ratio against a peer timed in the same run, a
latency) fails it only under ``--check-speed``, since on a shared machine timings move
with the load (the test suite never asks for it).
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, field


@dataclass
class Check:
    """One threshold: ``value op bound`` must hold; ``value`` is the worst seen and
    ``where`` the case it came from."""

    label: str
    op: str
    bound: float
    unit: str = ""
    fmt: str = ".2g"
    value: float | None = None
    where: str = ""
    speed: bool = False

    def holds(self, value: float) -> bool:
        if self.op == "≤":
            return value <= self.bound
        if self.op == "≥":
            return value >= self.bound
        return value == self.bound

    def _worse(self, value: float) -> bool:
        """Whether ``value`` is further from holding than the worst kept (NaN: worst)."""
        if self.value is None or math.isnan(value):
            return True
        if math.isnan(self.value):
            return False
        if self.op == "≤":
            return value > self.value
        if self.op == "≥":
            return value < self.value
        return abs(value - self.bound) > abs(self.value - self.bound)

    @property
    def ok(self) -> bool:
        return self.value is None or self.holds(self.value)

    def line(self) -> str:
        bound = f"{self.bound:g}{' ' + self.unit if self.unit else ''}"
        head = f"check {self.label} {self.op} {bound}{' (speed)' if self.speed else ''}"
        if self.ok:
            return f"{head}: ok"
        where = f", {self.where}" if self.where else ""
        return f"{head}: FAILED ({format(self.value, self.fmt)}{where})"


@dataclass
class Checks:
    """A run's checks, in the order they were first held."""

    items: dict[str, Check] = field(default_factory=dict)

    def hold(
        self,
        label: str,
        value: float,
        op: str,
        bound: float,
        *,
        unit: str = "",
        where: str = "",
        fmt: str = ".2g",
        speed: bool = False,
    ) -> bool:
        """Record ``value`` (a figure of case ``where``) against the check ``label``
        (``op`` one of ``≤``, ``≥``, ``=``; ``speed``: a timing check); the check keeps
        the worst value. Returns whether this value holds."""
        check = self.items.setdefault(label, Check(label, op, bound, unit, fmt, speed=speed))
        if check._worse(float(value)):
            check.value, check.where = float(value), where
        return check.holds(float(value))

    @property
    def failed(self) -> list[Check]:
        """The correctness checks that failed."""
        return [c for c in self.items.values() if not c.ok and not c.speed]

    @property
    def failed_speed(self) -> list[Check]:
        """The speed checks that failed."""
        return [c for c in self.items.values() if not c.ok and c.speed]

    def status(self, args: argparse.Namespace) -> int:
        """The run's exit status: 1 when a correctness check failed under ``--check``
        or a speed check under ``--check-speed``, else 0."""
        if getattr(args, "check", False) and self.failed:
            return 1
        return 1 if getattr(args, "check_speed", False) and self.failed_speed else 0

    def lines(self) -> list[str]:
        return [c.line() for c in self.items.values()]

    def print(self) -> None:
        for line in self.lines():
            print(line)


def add_speed_check_argument(p: argparse.ArgumentParser) -> None:
    """``--check-speed``: the speed checks fail the run (exit status 1)."""
    p.add_argument(
        "--check-speed",
        action="store_true",
        help="exit 1 if a speed check (a ratio against a peer timed in the same run, or a "
        "latency; printed as a check line) fails; they depend on the machine's load, so "
        "only a quiet machine should gate on them",
    )
