"""Per-tick benchmark (filled in by the Backends work)."""

from __future__ import annotations

import argparse


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--ticks", type=int, default=2000)


def main(args: argparse.Namespace) -> int:
    raise SystemExit("qpik bench: not available yet")
