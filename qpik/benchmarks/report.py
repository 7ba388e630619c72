"""What the benches report besides their console tables: the header naming a run (the
machine, the versions, the git commit, the command; :func:`run_environment` for the
console's one line), and the Markdown file that ``--markdown FILE`` writes
(:class:`Report`): that header, then the run's tables and notes, then its checks
(:class:`~qpik.benchmarks.checks.Checks`, importable from here as well).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import platform
import shlex
import subprocess
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

from .checks import Check, Checks, add_speed_check_argument  # noqa: F401 - importable here

CORE_DISTS = ("qpik", "numpy", "mujoco", "numba", "mink")
"""The distributions every header names."""
PEER_DISTS = {
    "placo": "placo",
    "tracik": "pytracik",
    "rtb": "roboticstoolbox-python",
    "ray": "ray",
}
"""A peer's name in the benches → its distribution."""


# -- the run's header --------------------------------------------------------------------


def version(dist: str) -> str | None:
    """The installed version of distribution ``dist``, or None."""
    from importlib import metadata

    if dist == "qpik":
        from .. import __version__

        return __version__
    if dist == "mujoco":
        try:
            import mujoco
        except ImportError:
            return None
        return str(mujoco.__version__)
    try:
        return metadata.version(dist)
    except metadata.PackageNotFoundError:
        return None


def cpu_model() -> str:
    """The processor's name (``/proc/cpuinfo``'s ``model name`` on Linux)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def host() -> str:
    """CPU model, core count (and how many this process may use), OS, architecture."""
    cores = os.cpu_count() or 0
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else cores
    system = f"{platform.system()} {platform.release()}"
    with contextlib.suppress(AttributeError, OSError, KeyError):  # not a Linux with one
        system += f", {platform.freedesktop_os_release()['PRETTY_NAME']}"
    return f"{cpu_model()}, {cores} cores ({usable} usable), {system}, {platform.machine()}"


def commit(root: str | os.PathLike[str] | None = None) -> str:
    """The git commit of the checkout at ``root`` (default: the one qpik runs from),
    with ``+ local changes`` when its tracked files differ from it, or ``not a
    checkout``."""
    root = Path(root) if root is not None else Path(__file__).resolve().parents[2]
    if not (root / ".git").exists():
        return "not a checkout"

    def git(*words: str) -> str:
        out = subprocess.run(
            ["git", "-C", str(root), *words], capture_output=True, text=True, check=True
        )
        return out.stdout.strip()

    try:
        head = git("rev-parse", "--short=12", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no")
    except (OSError, subprocess.CalledProcessError):
        return "not a checkout (git cannot read it)"
    return head + (" + local changes" if dirty else "")


def command_line(
    prefix: str, add_arguments: Callable[[argparse.ArgumentParser], None], args: object
) -> str:
    """The command that reproduces the run: ``prefix`` and every option of the bench's
    parser (built by ``add_arguments``) with its value in ``args``, defaults spelled out."""
    parser = argparse.ArgumentParser(add_help=False)
    add_arguments(parser)
    words = prefix.split()
    for action in parser._actions:
        if not action.option_strings:
            continue
        option = max(action.option_strings, key=len)
        value = getattr(args, action.dest, action.default)
        if action.nargs == 0:  # a flag
            if value:
                words.append(option)
        elif isinstance(value, (list, tuple)):
            words += [option, *(str(v) for v in value)]
        elif value is not None:
            words += [option, str(value)]
    return shlex.join(words)


def run_environment(dists: Sequence[str]) -> str:
    """What a benchmark ran on, for its header: the versions of ``dists`` (distribution
    names) and MuJoCo, the Python, the machine and its usable CPUs."""
    import os
    import platform
    from importlib import metadata

    import mujoco

    def version(dist: str) -> str:
        try:
            return metadata.version(dist)
        except metadata.PackageNotFoundError:
            return "?"

    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    parts = [f"{d} {version(d)}" for d in dists] + [f"mujoco {mujoco.__version__}"]
    return (
        ", ".join(parts) + f", {platform.python_implementation()} "
        f"{platform.python_version()}, {platform.machine()} x{cpus}"
    )


# -- the Markdown report -----------------------------------------------------------------


def _cell(text: object) -> str:
    return str(text).replace("|", "\\|").replace("*", "\\*")


@dataclass
class Table:
    """A Markdown table: ``caption`` above it, the first ``left`` columns left-aligned,
    the others (figures) right-aligned."""

    caption: str
    columns: Sequence[str]
    left: int = 1
    rows: list[list[str]] = field(default_factory=list)

    def add(self, *cells: object) -> None:
        if len(cells) != len(self.columns):
            raise ValueError(f"{len(cells)} cells for {len(self.columns)} columns")
        self.rows.append([str(c) for c in cells])

    def markdown(self) -> str:
        align = [":--" if i < self.left else "--:" for i in range(len(self.columns))]
        lines = [f"**{self.caption}**", ""] if self.caption else []
        for row in (self.columns, align, *self.rows):
            cells = row if row is align else [_cell(c) for c in row]
            lines.append("| " + " | ".join(cells) + " |")
        return "\n".join(lines)


class Report:
    """The Markdown file of one bench run (module docstring): ``command`` is the bench's
    name (``qpik bench ik``), ``add_arguments`` its parser's options, ``args`` the parsed
    ones (the header's command line is rebuilt from them); ``peers`` maps each peer the
    run asked for (``placo``, ``tracik``, ``rtb``, ``ray``) to whether it ran."""

    def __init__(
        self,
        command: str,
        add_arguments: Callable[[argparse.ArgumentParser], None],
        args: object,
        peers: dict[str, bool] | None = None,
    ) -> None:
        self.command = command_line(command, add_arguments, args)
        self.peers = dict(peers or {})
        self.blocks: list[str | Table] = []

    def table(self, caption: str, columns: Sequence[str], left: int = 1) -> Table:
        """A new table, placed after what the report holds so far."""
        table = Table(caption, list(columns), left)
        self.add(table)
        return table

    def add(self, block: str | Table) -> None:
        """Place a table or a paragraph (Markdown) after what the report holds so far."""
        self.blocks.append(block)

    def note(self, text: str) -> None:
        """A paragraph (Markdown), placed after what the report holds so far."""
        self.blocks.append(text)

    def header(self) -> str:
        def named(dist: str) -> str:
            v = version(dist)
            return f"{dist} {v}" if v else f"{dist} not installed"

        versions = ", ".join(named(d) for d in CORE_DISTS)
        peers = [
            named(PEER_DISTS[p]) if ran else f"{PEER_DISTS[p]} not run"
            for p, ran in self.peers.items()
        ]
        if peers:
            versions += "; peers: " + ", ".join(peers)
        date = datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
        python = f"{platform.python_implementation()} {platform.python_version()}"
        return "\n".join(
            [
                f"- **Host**: {host()}",
                f"- **Python**: {python}",
                f"- **Versions**: {versions}",
                f"- **Commit**: {commit()}",
                f"- **Date**: {date}",
                f"- **Command**: `{self.command}`",
            ]
        )

    def markdown(self, checks: Checks | None = None) -> str:
        parts = [self.header()]
        for block in self.blocks:
            parts.append(block.markdown() if isinstance(block, Table) else block)
        if checks is not None and checks.items:
            lines = "\n".join("- " + line.replace("*", "\\*") for line in checks.lines())
            parts.append(f"**Checks** (`--check` exits with status 1 if one fails)\n\n{lines}")
        return "\n\n".join(parts) + "\n"

    def write(self, path: str | os.PathLike[str], checks: Checks | None = None) -> None:
        """Write the report to ``path`` (its folders made as needed)."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(self.markdown(checks), encoding="utf-8")


def add_markdown_argument(p: argparse.ArgumentParser) -> None:
    """The benches' ``--markdown FILE`` option."""
    p.add_argument(
        "--markdown",
        metavar="FILE",
        help="also write the tables as Markdown to FILE, with a header naming the host, "
        "the versions, the git commit, the date and this command",
    )


def finish(report: Report, checks: Checks | None, path: str | None) -> None:
    """Write ``report`` to ``path`` when one was given, and say so."""
    if path:
        report.write(path, checks)
        print(f"Markdown written to {path}")
