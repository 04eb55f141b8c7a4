"""Argument types and the parser class of the ``hybridsusp`` command line: every mistake in the
arguments is one line ``hybridsusp: error: ...`` and exit code 2."""

from __future__ import annotations

import argparse
import sys

__all__ = ["EXIT_USAGE", "OneLineParser", "positive_float", "positive_int", "travel_points", "MAX_POINTS"]

EXIT_USAGE = 2


def positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (value > 0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"{text!r} must be a finite number > 0")
    return value


def positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if value <= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be > 0")
    return value


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line, ``hybridsusp: error: ...``, and exit 2."""

    def error(self, message: str):
        sys.stderr.write(f"hybridsusp: error: {self.prog}: {' '.join(message.split())} (see {self.prog} --help)\n")
        sys.exit(EXIT_USAGE)


MAX_POINTS = 10_001
"""Most travel points ``kinematics --points`` computes (each is a MuJoCo solve)."""


def travel_points(text: str) -> int:
    value = positive_int(text)
    if not 2 <= value <= MAX_POINTS:
        raise argparse.ArgumentTypeError(f"{text!r} must lie in 2..{MAX_POINTS}")
    return value
